"""What a model tells the exporter: the module to trace, its example inputs and its tensor specs.

Every architecture that can be exported implements ``ExportableModel``; the one export path in
``export/`` relies on nothing else, so adding a family never touches the exporter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import torch
from torch import nn

from uavloc.model_metadata import TensorSpec


@dataclass
class ExportSpec:
    """Inputs/outputs of the exported graph and how closely onnxruntime must match PyTorch."""

    family: str
    inputs: list[TensorSpec]
    outputs: list[TensorSpec]
    dynamic_batch: bool = True
    # Dynamic axes beyond the batch: {input name: {axis: dim name}}; None = axis 0 of every input.
    dynamic_axes: dict[str, dict[int, str]] | None = None
    # Dims that must stay multiples of k (e.g. image sides of a stride-8 network): {dim name: k}.
    axis_multiples: dict[str, int] = field(default_factory=dict)
    atol: float = 1e-4
    rtol: float = 1e-3
    class_names: list[str] = field(default_factory=list)
    normalization: dict[str, Any] = field(default_factory=dict)
    preprocessing: dict[str, Any] = field(default_factory=dict)
    # Exporter the family needs regardless of the config (e.g. False for torchvision's detectors,
    # which export with the TorchScript-based one); None = the config's ``export.dynamo``.
    dynamo: bool | None = None


@runtime_checkable
class ExportableModel(Protocol):
    """Protocol of a model ``export`` can write to ONNX."""

    family: str

    def export_module(self) -> nn.Module:
        """An eval-mode module, reparameterised if needed, whose forward takes the spec's inputs."""
        ...

    def export_spec(self) -> ExportSpec:
        """Names, shapes, ranges and parity tolerance of the exported graph."""
        ...

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor, ...]:
        """Fresh random inputs in the valid range, for tracing and the parity check.

        A model may also define ``parity_inputs(generator)`` to check other dynamic sizes than the batch.
        """
        ...
