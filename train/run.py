"""The train and evaluate jobs behind ``python -m train`` and ``python -m train.eval``."""

from __future__ import annotations

import logging
import math
import os
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytorch_lightning as pl
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

from train.checkpoint import check_family, init_weights, load_task, resolve_checkpoint
from train.config_check import check_factories, check_targets, resolve_or_explain
from uavloc.errors import ConfigError, UavlocError
from uavloc.io_atomic import write_json_atomic

log = logging.getLogger(__name__)


def run_cli(job: Callable[[DictConfig], Any], cfg: DictConfig) -> Any:
    """Run ``job``; a user-facing error prints one line and exits with status 2 (no traceback)."""
    try:
        return job(cfg)
    except (UavlocError, InstantiationException) as exc:
        cause = user_error_behind(exc)
        if cause is None:
            raise
        print(f"error: {one_line(cause)}", file=sys.stderr)
        sys.exit(2)


def one_line(exc: BaseException) -> str:
    """The message of ``exc``; for one re-raised from a DataLoader worker (torch puts the worker's
    traceback into the message: ``Caught DataError in DataLoader worker ...``) its original last line."""
    text = str(exc)
    if "Original Traceback" not in text:
        return text
    last = text.rstrip().splitlines()[-1]
    kind, _, message = last.partition(": ")
    return message if message and kind.split(".")[-1] == type(exc).__name__ else last


def user_error_behind(exc: BaseException | None) -> UavlocError | None:
    """``exc`` itself when it is a ``UavlocError``, or the one a constructor raised under Hydra's
    ``instantiate`` (wrapped ``from`` it once per nesting level). A ``ValueError``/``KeyError`` that a
    configured constructor raised (``backbone 'resnet999'``, an image size the net cannot take) becomes
    a ``ConfigError`` naming the config node; None when the cause is something else, or when
    ``HYDRA_FULL_ERROR=1`` asks for the traceback."""
    node = None
    while exc is not None and not isinstance(exc, UavlocError):
        if isinstance(exc, InstantiationException):
            found = re.search(r"full_key: (\S+)", str(exc))
            node = found.group(1) if found else node
        elif isinstance(exc, (ValueError, KeyError)) and node and os.environ.get("HYDRA_FULL_ERROR") != "1":
            message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            return ConfigError(f"{node}: {message} (HYDRA_FULL_ERROR=1 for the traceback)")
        exc = exc.__cause__
    return exc


def is_child_rank() -> bool:
    """True in the extra processes a DDP launcher starts (they re-run the whole script)."""
    return any(int(os.environ.get(k, "0") or 0) > 0 for k in ("LOCAL_RANK", "RANK", "NODE_RANK"))


def validate(cfg: DictConfig) -> None:
    """Resolve interpolations and check every ``_target_`` node's keys (one-line errors)."""
    resolve_or_explain(cfg)
    check_factories(cfg)
    check_targets(cfg)


def build_datamodule(cfg: DictConfig, fill_model_keys: bool = True) -> pl.LightningDataModule:
    """Instantiate ``cfg.data``; for training, fill the model keys that come from the data (class counts ...)."""
    datamodule = instantiate(cfg.data)
    if not fill_model_keys:
        return datamodule
    overrides = datamodule.model_overrides() if hasattr(datamodule, "model_overrides") else {}
    for key, value in overrides.items():
        current = OmegaConf.select(cfg.model, key)
        if current is None:
            with open_dict(cfg):
                OmegaConf.update(cfg.model, key, value, merge=False)
        elif current != value:
            raise ConfigError(
                f"model.{key}={current} but the data has {value}: set model.{key}={value} (or null to take it from the data)"
            )
    return datamodule


def build_trainer(cfg: DictConfig, **overrides: Any) -> pl.Trainer:
    """The Trainer of ``cfg.trainer`` with the callbacks and loggers of their config groups."""
    callbacks = [
        instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c is not None and "_target_" in c
    ]
    loggers = [
        instantiate(c) for c in (cfg.get("logger") or {}).values() if c is not None and "_target_" in c
    ]
    return instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False, **overrides)


def scalar_metrics(metrics: dict[str, Any]) -> dict[str, float | None]:
    """Plain floats for JSON (NaN/Inf become null)."""
    out: dict[str, float | None] = {}
    for key, value in metrics.items():
        value = float(value.item() if hasattr(value, "item") else value)
        out[key] = value if math.isfinite(value) else None
    return dict(sorted(out.items()))


def require_experiment(cfg: DictConfig) -> None:
    """Refuse to run without a model and data (i.e. without ``experiment=<name>``)."""
    if cfg.get("model") is None or cfg.get("data") is None:
        names = sorted(
            p.stem for p in (Path(__file__).resolve().parents[1] / "configs" / "experiment").glob("*.yaml")
        )
        raise ConfigError(f"no experiment chosen: pass experiment=<name>, one of {', '.join(names)}")


# What a training run writes into its folder; Hydra's own .hydra/ and log file belong to the new run.
RUN_PRODUCTS = ("checkpoints", "tensorboard", "plots", "metrics.json", "rank_checksums.json")


def clear_previous_run(output_dir: Path) -> list[str]:
    """Remove an earlier run's products before ``overwrite=true`` starts afresh in its folder.

    Without this the new run's TensorBoard events land beside the old ones (TensorBoard and
    ``benchmarks/training_curves.py`` then draw both as one curve) and stale ``epoch=*.ckpt`` files
    stay next to the new ``best.ckpt``. Returns the names removed.
    """
    removed = []
    for name in RUN_PRODUCTS:
        path = output_dir / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
        else:
            continue
        removed.append(name)
    if removed:
        log.info("overwrite=true: removed the previous run's %s from %s", ", ".join(removed), output_dir)
    return removed


def train(cfg: DictConfig) -> dict[str, Any]:
    """Fit ``cfg.model`` on ``cfg.data``; optionally test the best checkpoint; write metrics.json."""
    require_experiment(cfg)
    validate(cfg)
    pl.seed_everything(cfg.seed, workers=True)
    output_dir = Path(cfg.paths.output_dir)
    ckpt_path = resolve_checkpoint(cfg.get("ckpt_path"), output_dir)
    existing = sorted((output_dir / "checkpoints").glob("*.ckpt"))
    if ckpt_path is None and existing and not cfg.get("overwrite", False) and not is_child_rank():
        raise ConfigError(
            f"{output_dir} already holds checkpoints: resume with ckpt_path=last, "
            f"start another run with run_name=<new name>, or pass overwrite=true"
        )
    init_path, init_checkpoint = None, None
    family = family_of_task(OmegaConf.select(cfg, "model._target_"))
    if cfg.get("init_from"):  # checked before the data is built: a wrong file fails at once
        if ckpt_path is not None:
            raise ConfigError(
                "init_from and ckpt_path both given: ckpt_path resumes a run, init_from starts one; pass one"
            )
        init_path = resolve_checkpoint(cfg.init_from, output_dir)
        init_checkpoint = check_family(init_path, family, "init_from")  # read once, loaded below
    datamodule = build_datamodule(cfg)
    task = instantiate(cfg.model, _convert_="all")
    task.run_config = OmegaConf.to_container(cfg, resolve=True)
    if init_path is not None:
        loaded, skipped = init_weights(task, init_checkpoint, init_path)
        log.info(
            "init_from %s: %d tensors loaded, %d kept fresh %s", init_path, loaded, len(skipped), skipped[:5]
        )
    if ckpt_path is None and cfg.get("overwrite", False) and cfg.get("train", True) and not is_child_rank():
        clear_previous_run(output_dir)  # after the config, data and model built: a bad run keeps the old one
    trainer = build_trainer(cfg)
    if cfg.get("train", True):
        trainer.fit(task, datamodule=datamodule, ckpt_path=str(ckpt_path) if ckpt_path else None)
    metrics: dict[str, Any] = dict(trainer.callback_metrics)
    monitored = [c for c in trainer.checkpoint_callbacks if getattr(c, "monitor", None)]
    best = (monitored[0].best_model_path if monitored else "") or ""
    if cfg.get("test", False):
        fast = bool(cfg.trainer.get("fast_dev_run", False))
        trainer.test(task, datamodule=datamodule, ckpt_path=None if (fast or not best) else best)
        metrics.update(trainer.callback_metrics)
    result = {"metrics": scalar_metrics(metrics), "best_checkpoint": best, "output_dir": str(output_dir)}
    if trainer.is_global_zero:
        write_json_atomic(output_dir / "metrics.json", result)
        log.info("metrics: %s", result["metrics"])
    return result


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Test a checkpoint on ``cfg.data`` (split ``data.split``); write metrics.json + TensorBoard scalars."""
    require_experiment(cfg)
    validate(cfg)
    pl.seed_everything(cfg.seed, workers=True)
    ckpt_path = resolve_checkpoint(cfg.get("ckpt_path"), cfg.train_dir)
    if ckpt_path is None:
        raise ConfigError("ckpt_path is required: pass ckpt_path=<file.ckpt> or ckpt_path=last")
    family = OmegaConf.select(cfg, "model._target_")
    task, checkpoint = load_task(ckpt_path, expected_family=family_of_task(family))
    for key, value in (cfg.get("task_overrides") or {}).items():  # evaluation-only switches (baselines ...)
        if key not in task.hparams:
            raise ConfigError(
                f"task_overrides.{key}: the task has no such setting; valid: {', '.join(sorted(task.hparams))}"
            )
        task.hparams[key] = OmegaConf.to_container(value) if OmegaConf.is_config(value) else value
    saved_model_cfg = OmegaConf.create(checkpoint["uavloc"]["config"]["model"])
    with open_dict(cfg):
        cfg.model = saved_model_cfg  # the checkpoint's architecture wins over the current YAML
    datamodule = build_datamodule(cfg, fill_model_keys=False)
    trainer = build_trainer(cfg)
    trainer.test(task, datamodule=datamodule)
    output_dir = Path(cfg.paths.output_dir)
    result = {
        "metrics": scalar_metrics(dict(trainer.callback_metrics)),
        "checkpoint": str(ckpt_path),
        "split": str(OmegaConf.select(cfg, "data.split", default="test")),
        "output_dir": str(output_dir),
    }
    if trainer.is_global_zero:
        write_json_atomic(output_dir / "metrics.json", result)
        log.info("metrics: %s", result["metrics"])
    return result


def family_of_task(task_target: str | None) -> str | None:
    """Family of a task class path (its ``family`` attribute), or None when unknown."""
    if not task_target:
        return None
    from hydra.utils import get_class

    return getattr(get_class(task_target), "family", None) or None
