"""Open an exported uavloc ONNX model, read its metadata and run it with validated inputs."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import InputError, ModelFileError
from uavloc.model_metadata import ModelMetadata, TensorSpec

_NUMPY_DTYPES = {"float32": np.float32, "float16": np.float16, "int64": np.int64, "uint8": np.uint8}


class OnnxModel:
    """An onnxruntime session plus the uavloc metadata of the file it came from."""

    def __init__(self, path: Path, session: Any, metadata: ModelMetadata):
        self.path = path
        self.session = session
        self.metadata = metadata
        self.input_specs = {spec.name: spec for spec in metadata.inputs}
        self.output_names = [o.name for o in session.get_outputs()]

    @property
    def family(self) -> str:
        return self.metadata.family

    @property
    def class_names(self) -> list[str]:
        return self.metadata.class_names

    def __repr__(self) -> str:
        return f"OnnxModel({self.path.name}, family={self.family}, inputs={list(self.input_specs)})"

    def validate(self, inputs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Check names, shapes, dtypes and value ranges; return arrays ready for onnxruntime."""
        missing = [name for name in self.input_specs if name not in inputs]
        extra = [name for name in inputs if name not in self.input_specs]
        if missing or extra:
            raise InputError(
                f"{self.path.name}: expected inputs {list(self.input_specs)}, "
                f"got {list(inputs)} (missing {missing}, unexpected {extra})"
            )
        feeds = {
            name: _check_tensor(self.path.name, spec, inputs[name]) for name, spec in self.input_specs.items()
        }
        batch = {a.shape[0] for name, a in feeds.items() if isinstance(self.input_specs[name].shape[0], str)}
        if len(batch) > 1:
            raise InputError(f"{self.path.name}: inputs disagree on the batch size ({sorted(batch)})")
        return feeds

    def run(self, inputs: Mapping[str, Any] | None = None, **named: Any) -> dict[str, np.ndarray]:
        """Run on validated inputs given as a mapping or keywords; returns outputs by name."""
        feeds = self.validate({**(inputs or {}), **named})
        outputs = self.session.run(self.output_names, feeds)
        return dict(zip(self.output_names, outputs))


def _check_tensor(source: str, spec: TensorSpec, value: Any) -> np.ndarray:
    array = np.asarray(value)
    want = _NUMPY_DTYPES.get(spec.dtype)
    if want is None:
        raise ModelFileError(f"{source}: input {spec.name} has an unsupported dtype {spec.dtype}")
    if np.issubdtype(np.dtype(want), np.floating):
        if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
            raise InputError(f"{source}: input {spec.name} must be numeric, got dtype {array.dtype}")
        array = np.ascontiguousarray(array, dtype=want)
        if not np.all(np.isfinite(array)):
            raise InputError(f"{source}: input {spec.name} contains NaN or Inf; clean the input first")
    elif array.dtype != want:
        if not np.can_cast(array.dtype, want, casting="same_kind"):
            raise InputError(f"{source}: input {spec.name} must be {spec.dtype}, got {array.dtype}")
        array = np.ascontiguousarray(array, dtype=want)
    if array.ndim != len(spec.shape):
        raise InputError(f"{source}: input {spec.name} must have shape {spec.shape}, got {list(array.shape)}")
    for axis, (want_dim, got_dim) in enumerate(zip(spec.shape, array.shape)):
        if isinstance(want_dim, int) and want_dim != got_dim:
            raise InputError(
                f"{source}: input {spec.name} axis {axis} must be {want_dim}, got shape {list(array.shape)}"
            )
        if isinstance(want_dim, str) and got_dim == 0:
            raise InputError(f"{source}: input {spec.name} is empty along axis {axis} ({want_dim})")
    if spec.value_range is not None and array.size:
        lo, hi = spec.value_range
        amin, amax = float(array.min()), float(array.max())
        if amin < lo or amax > hi:
            raise InputError(
                f"{source}: input {spec.name} values must lie in [{lo}, {hi}], got [{amin:.4g}, {amax:.4g}]"
            )
    return array


def read_metadata(path: str | os.PathLike) -> ModelMetadata:
    """Read only the uavloc metadata of an ONNX file (no session is created)."""
    import onnx

    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file; export one with `python -m export experiment=...`")
    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception as exc:  # onnx raises DecodeError, OSError, ... for a corrupt file
        raise ModelFileError(
            f"{path}: not a readable ONNX file ({type(exc).__name__}); re-export it"
        ) from exc
    return ModelMetadata.from_props({p.key: p.value for p in proto.metadata_props}, source=str(path))


def update_preprocessing(proto: Any, updates: dict[str, Any], source: str) -> None:
    """Merge ``updates`` into the ``uavloc.preprocessing`` metadata of an in-memory ONNX ``proto``
    (the rest of the metadata is kept as exported); ``source`` names the file in the error."""
    for prop in proto.metadata_props:
        if prop.key == "uavloc.preprocessing":
            prop.value = json.dumps({**json.loads(prop.value), **updates}, sort_keys=True)
            return
    raise ModelFileError(f"{source}: no uavloc metadata; export it with `python -m export`")


def load(
    path: str | os.PathLike,
    family: str | Sequence[str] | None = None,
    providers: Sequence[str] | None = None,
    intra_op_threads: int | None = None,
    spin: bool = True,
) -> OnnxModel:
    """Open an exported model; with ``family`` given, refuse a file of any other family.

    ``spin=False`` stops onnxruntime's idle worker threads from busy-waiting: right when other
    threads of the caller (a renderer, a second model) need the same cores.
    """
    import onnxruntime as ort

    path = Path(path)
    metadata = read_metadata(path)
    if family is not None:
        allowed = [family] if isinstance(family, str) else list(family)
        if metadata.family not in allowed:
            raise ModelFileError(
                f"{path}: this is a '{metadata.family}' model, expected {' or '.join(repr(f) for f in allowed)}; "
                f"pass a file exported from a {allowed[0]} experiment"
            )
    options = ort.SessionOptions()
    if intra_op_threads:
        options.intra_op_num_threads = int(intra_op_threads)
    if not spin:
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    providers = list(providers) if providers else _default_providers(ort)
    try:
        session = ort.InferenceSession(str(path), sess_options=options, providers=providers)
    except Exception as exc:
        raise ModelFileError(f"{path}: onnxruntime could not load it ({exc}); re-export the model") from exc
    return OnnxModel(path, session, metadata)


def _default_providers(ort: Any) -> list[str]:
    available = ort.get_available_providers()
    preferred = [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in available]
    return preferred or available
