"""The one ONNX export path for every family: trace, check, parity-test, stamp metadata, write atomically."""

from __future__ import annotations

import io
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
import torch
from torch import nn

import uavloc
from models.export_api import ExportableModel, ExportSpec
from uavloc.errors import UavlocError
from uavloc.io_atomic import write_bytes_atomic
from uavloc.model_metadata import ModelMetadata

log = logging.getLogger(__name__)


class ExportParityError(UavlocError):
    """onnxruntime's output differs from PyTorch's by more than the family's tolerance."""


@dataclass
class ParityReport:
    """Largest absolute and relative difference between onnxruntime and PyTorch, per output."""

    batch_size: int
    max_abs: dict[str, float]
    max_rel: dict[str, float]
    passed: bool

    def as_dict(self) -> dict:
        return {
            "batch_size": self.batch_size,
            "max_abs": self.max_abs,
            "max_rel": self.max_rel,
            "passed": self.passed,
        }


def export_onnx(
    net: nn.Module,
    path: str | Path,
    *,
    opset: int = 18,
    dynamo: bool = True,
    trace_batch_size: int = 2,
    parity_batch_size: int = 3,
    seed: int = 0,
    model_name: str = "",
    config_yaml: str = "",
    git_commit: str = "",
) -> tuple[Path, ModelMetadata]:
    """Export ``net`` (an ``ExportableModel``) to ``path``; raise if the parity check fails."""
    if not isinstance(net, ExportableModel):
        raise TypeError(f"{type(net).__name__} does not implement models.export_api.ExportableModel")
    path = Path(path)
    net = net.eval()
    spec = net.export_spec()
    module = net.export_module().eval()
    generator = torch.Generator().manual_seed(seed)
    example = net.random_export_inputs(trace_batch_size, generator)
    proto = _trace(module, example, spec, opset, dynamo if spec.dynamo is None else spec.dynamo)
    onnx.checker.check_model(proto, full_check=True)
    # Fresh inputs of another batch size: catches a batch axis that was baked in at trace time.
    if hasattr(net, "parity_inputs"):
        parity_inputs = net.parity_inputs(generator)
    else:
        parity_inputs = net.random_export_inputs(
            parity_batch_size if spec.dynamic_batch else trace_batch_size, generator
        )
    # A family whose outputs vary in length (detectors) checks parity its own way, e.g. by matching.
    checker = getattr(net, "check_export_parity", None) or check_parity
    parity = checker(module, proto, spec, parity_inputs)
    metadata = ModelMetadata(
        family=spec.family,
        model_name=model_name,
        uavloc_version=uavloc.__version__,
        inputs=spec.inputs,
        outputs=spec.outputs,
        class_names=list(spec.class_names),
        normalization=dict(spec.normalization),
        preprocessing=dict(spec.preprocessing),
        config_yaml=config_yaml,
        git_commit=git_commit,
        exported_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        parity=parity.as_dict(),
    )
    if not parity.passed:
        raise ExportParityError(
            f"{path.name}: onnxruntime differs from PyTorch beyond atol={spec.atol}, rtol={spec.rtol}: "
            f"max_abs={parity.max_abs}, max_rel={parity.max_rel}; check for ops the exporter changes"
        )
    del proto.metadata_props[:]
    for key, value in metadata.to_props().items():
        proto.metadata_props.add(key=key, value=value)
    write_bytes_atomic(path, proto.SerializeToString())
    log.info("wrote %s (parity max_abs=%s)", path, parity.max_abs)
    return path, metadata


def _trace(module: nn.Module, example: tuple[torch.Tensor, ...], spec: ExportSpec, opset: int, dynamo: bool):
    input_names = [t.name for t in spec.inputs]
    output_names = [t.name for t in spec.outputs]
    if len(example) != len(input_names):
        raise ValueError(f"export spec names {len(input_names)} inputs but the model gave {len(example)}")
    kwargs: dict = dict(
        input_names=input_names, output_names=output_names, opset_version=opset, dynamo=dynamo
    )
    axes = spec.dynamic_axes
    if axes is None:
        axes = {name: {0: "batch"} for name in input_names} if spec.dynamic_batch else {}
    if axes and dynamo:
        dims: dict[str, object] = {}
        for name in sorted({n for a in axes.values() for n in a.values()}):
            k = int(spec.axis_multiples.get(name, 1))
            dims[name] = (
                k * torch.export.Dim(f"{name}_div{k}", min=1) if k > 1 else torch.export.Dim(name, min=1)
            )
        kwargs["dynamic_shapes"] = tuple(
            {axis: dims[dim] for axis, dim in axes.get(name, {}).items()} or None for name in input_names
        )
    elif axes:
        out_axes = {t.name: {i: d for i, d in enumerate(t.shape) if isinstance(d, str)} for t in spec.outputs}
        kwargs["dynamic_axes"] = {**axes, **{name: a for name, a in out_axes.items() if a}}
    with torch.no_grad():
        if dynamo:
            return torch.onnx.export(module, example, None, external_data=False, **kwargs).model_proto
        buffer = io.BytesIO()
        torch.onnx.export(module, example, buffer, **kwargs)
    return onnx.load_from_string(buffer.getvalue())


def check_parity(
    module: nn.Module, proto: onnx.ModelProto, spec: ExportSpec, inputs: tuple[torch.Tensor, ...]
) -> ParityReport:
    """Run the same fresh inputs through PyTorch and onnxruntime and compare every output."""
    import onnxruntime as ort

    session = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"])
    feeds = {t.name: x.detach().cpu().numpy() for t, x in zip(spec.inputs, inputs)}
    got = session.run([t.name for t in spec.outputs], feeds)
    with torch.no_grad():
        want = module(*inputs)
    want = [want] if isinstance(want, torch.Tensor) else list(want)
    max_abs, max_rel, passed = {}, {}, True
    for tensor_spec, g, w in zip(spec.outputs, got, want):
        w = w.detach().cpu().numpy().astype(np.float64)
        g = np.asarray(g, dtype=np.float64)
        if g.shape != w.shape:
            raise ExportParityError(
                f"output {tensor_spec.name}: onnxruntime shape {g.shape} != torch {w.shape}"
            )
        diff = np.abs(g - w)
        max_abs[tensor_spec.name] = float(diff.max(initial=0.0))
        max_rel[tensor_spec.name] = float(diff.max(initial=0.0) / max(np.abs(w).max(initial=0.0), 1e-12))
        passed &= bool(np.all(diff <= spec.atol + spec.rtol * np.abs(w)))
    return ParityReport(batch_size=int(inputs[0].shape[0]), max_abs=max_abs, max_rel=max_rel, passed=passed)
