"""The metadata every exported ONNX file carries, written by `export` and read by `uavloc.model`.

Stored as ONNX ``metadata_props`` string pairs under the ``uavloc.`` prefix so any ONNX tool shows
them and no side-car file can go missing.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from uavloc.errors import ModelFileError

FORMAT_VERSION = 1
PREFIX = "uavloc."


@dataclass
class TensorSpec:
    """Name, shape (ints, or a string for a dynamic axis), dtype and the valid value range of a tensor."""

    name: str
    shape: list[int | str]
    dtype: str = "float32"
    value_range: tuple[float, float] | None = None
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TensorSpec:
        rng = data.get("value_range")
        return cls(
            name=data["name"],
            shape=list(data["shape"]),
            dtype=data.get("dtype", "float32"),
            value_range=tuple(rng) if rng is not None else None,
            description=data.get("description", ""),
        )


@dataclass
class ModelMetadata:
    """What a runtime needs to know about an exported model without importing the training code."""

    family: str
    inputs: list[TensorSpec]
    outputs: list[TensorSpec]
    model_name: str = ""
    uavloc_version: str = ""
    format_version: int = FORMAT_VERSION
    class_names: list[str] = field(default_factory=list)
    normalization: dict[str, Any] = field(default_factory=dict)
    preprocessing: dict[str, Any] = field(default_factory=dict)
    config_yaml: str = ""
    git_commit: str = ""
    exported_at: str = ""
    parity: dict[str, Any] = field(default_factory=dict)

    def to_props(self) -> dict[str, str]:
        """Flatten to the string pairs ONNX ``metadata_props`` holds."""
        plain = {
            "family": self.family,
            "model_name": self.model_name,
            "uavloc_version": self.uavloc_version,
            "format_version": str(self.format_version),
            "git_commit": self.git_commit,
            "exported_at": self.exported_at,
            "config_yaml": self.config_yaml,
        }
        encoded = {
            "inputs": [t.to_dict() for t in self.inputs],
            "outputs": [t.to_dict() for t in self.outputs],
            "class_names": self.class_names,
            "normalization": self.normalization,
            "preprocessing": self.preprocessing,
            "parity": self.parity,
        }
        props = {PREFIX + k: v for k, v in plain.items()}
        props.update({PREFIX + k: json.dumps(v, sort_keys=True) for k, v in encoded.items()})
        return props

    @classmethod
    def from_props(cls, props: dict[str, str], source: str = "model") -> ModelMetadata:
        """Rebuild from ONNX ``metadata_props``; refuse files not written by `python -m export`."""
        if PREFIX + "family" not in props:
            raise ModelFileError(
                f"{source}: no uavloc metadata (uavloc.family missing); export it with `python -m export`"
            )
        try:
            version = int(props.get(PREFIX + "format_version", "0"))
            if version > FORMAT_VERSION:
                raise ModelFileError(
                    f"{source}: metadata format {version} is newer than this uavloc reads "
                    f"({FORMAT_VERSION}); upgrade uavloc"
                )

            def load(key: str, default: Any) -> Any:
                raw = props.get(PREFIX + key)
                return default if raw is None else json.loads(raw)

            return cls(
                family=props[PREFIX + "family"],
                model_name=props.get(PREFIX + "model_name", ""),
                uavloc_version=props.get(PREFIX + "uavloc_version", ""),
                format_version=version,
                git_commit=props.get(PREFIX + "git_commit", ""),
                exported_at=props.get(PREFIX + "exported_at", ""),
                config_yaml=props.get(PREFIX + "config_yaml", ""),
                inputs=[TensorSpec.from_dict(t) for t in load("inputs", [])],
                outputs=[TensorSpec.from_dict(t) for t in load("outputs", [])],
                class_names=list(load("class_names", [])),
                normalization=dict(load("normalization", {})),
                preprocessing=dict(load("preprocessing", {})),
                parity=dict(load("parity", {})),
            )
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ModelFileError(f"{source}: corrupt uavloc metadata ({exc}); re-export the model") from exc
