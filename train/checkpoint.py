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


def check_family(path: str | Path, expected_family: str | None, what: str = "ckpt_path") -> dict[str, Any]:
    """The checkpoint at ``path``, refused (one line) when it belongs to another model family."""
    checkpoint = read_checkpoint(path)
    family = checkpoint["uavloc"].get("family", "")
    if expected_family and family != expected_family:
        raise ConfigError(
            f"{what}={path}: checkpoint of the '{family}' family, but the experiment is '{expected_family}'; "
            f"pass a checkpoint trained with this family's experiment"
        )
    return checkpoint


def load_task(path: str | Path, expected_family: str | None = None) -> tuple[Any, dict[str, Any]]:
    """Rebuild the Lightning task from the model config stored in the checkpoint and load its weights."""
    checkpoint = check_family(path, expected_family)
    meta = checkpoint["uavloc"]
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


def init_weights(task: Any, checkpoint: dict[str, Any], path: str | Path) -> tuple[int, list[str]]:
    """Fine-tuning start: copy the tensors of ``checkpoint`` (read from ``path`` by ``check_family``)
    that match ``task`` by name and shape.

    Unlike ``ckpt_path`` (resume: optimizer, schedule and step come back too), only weights are taken;
    the run starts its own schedule at step 0. Returns (tensors loaded, names skipped). A checkpoint
    sharing no tensor with the task is refused.
    """
    own = task.state_dict()
    taken = {k: v for k, v in checkpoint["state_dict"].items() if k in own and own[k].shape == v.shape}
    if not taken:
        raise ConfigError(
            f"init_from={path}: no tensor matches this model by name and shape; pass matching weights"
        )
    task.load_state_dict(taken, strict=False)
    skipped = sorted(set(own) - set(taken))
    return len(taken), skipped
