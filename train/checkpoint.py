"""Find and open training checkpoints; rebuild a task from the config saved inside one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from uavloc.errors import ConfigError, DataError


def resolve_checkpoint(ckpt_path: str | None, run_dir: str | Path) -> Path | None:
    """``last``/``best`` -> ``<run_dir>/checkpoints/<name>.ckpt``; a path must exist; None stays None."""
    if ckpt_path in (None, "", "null"):
        return None
    if str(ckpt_path) in ("last", "best"):
        path = Path(run_dir) / "checkpoints" / f"{ckpt_path}.ckpt"
        if not path.is_file():
            raise ConfigError(
                f"ckpt_path={ckpt_path}: {path} does not exist; train this run first or pass ckpt_path=<file>"
            )
        return path
    path = Path(str(ckpt_path)).expanduser()
    if not path.is_file():
        raise ConfigError(f"ckpt_path={ckpt_path}: no such checkpoint file; pass an existing .ckpt or 'last'")
    return path


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a Lightning checkpoint written by ``python -m train`` (plain tensors and values: weights_only)."""
    path = Path(path)
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise DataError(
            f"{path}: not a readable checkpoint ({type(exc).__name__}); pick another file"
        ) from None
    if not isinstance(checkpoint, dict) or "uavloc" not in checkpoint or "state_dict" not in checkpoint:
        raise DataError(
            f"{path}: not a uavloc training checkpoint (no 'uavloc' section); train with python -m train"
        )
    return checkpoint


def load_task(path: str | Path, expected_family: str | None = None) -> tuple[Any, dict[str, Any]]:
    """Rebuild the Lightning task from the model config stored in the checkpoint and load its weights."""
    checkpoint = read_checkpoint(path)
    meta = checkpoint["uavloc"]
    family = meta.get("family", "")
    if expected_family and family != expected_family:
        raise ConfigError(
            f"{path}: checkpoint of the '{family}' family, but the experiment is '{expected_family}'; "
            f"pass a checkpoint trained with this experiment"
        )
    config = meta.get("config") or {}
    if "model" not in config:
        raise DataError(
            f"{path}: the checkpoint holds no model config; it was not written by python -m train"
        )
    task = instantiate(OmegaConf.create(config["model"]), _convert_="all")
    missing, unexpected = task.load_state_dict(checkpoint["state_dict"], strict=False)
    if missing or unexpected:
        raise DataError(
            f"{path}: weights do not fit the saved model config (missing {missing[:3]}, unexpected {unexpected[:3]})"
        )
    task.run_config = config
    return task, checkpoint
