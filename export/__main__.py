"""``python -m export experiment=<name> ckpt_path=<file|last|best>``: write ``<name>.onnx``."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from export.onnx_export import export_onnx
from train.checkpoint import load_task, resolve_checkpoint
from train.provenance import git_commit
from train.run import family_of_task, require_experiment, run_cli, validate
from uavloc.errors import ConfigError

log = logging.getLogger(__name__)


def export(cfg: DictConfig) -> Path:
    """Load the checkpoint, run the family's export hook and write a parity-checked ONNX file."""
    require_experiment(cfg)
    validate(cfg)
    ckpt_path = resolve_checkpoint(cfg.get("ckpt_path"), cfg.train_dir)
    if ckpt_path is None:
        raise ConfigError("ckpt_path is required: pass ckpt_path=<file.ckpt> or ckpt_path=last")
    task, checkpoint = load_task(
        ckpt_path, expected_family=family_of_task(OmegaConf.select(cfg, "model._target_"))
    )
    options = cfg.export
    inference = {k: v for k, v in OmegaConf.to_container(options.get("inference") or {}, resolve=True).items()
                 if v is not None}  # fmt: skip
    if inference:
        if not hasattr(task.plain_net, "set_inference"):
            raise ConfigError(
                f"export.inference={inference}: this family has no test-time settings to change; drop it"
            )
        try:
            task.plain_net.set_inference(**inference)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"export.inference={inference}: {exc}") from exc
    out = Path(options.path) if options.get("path") else Path(cfg.paths.output_dir) / f"{cfg.run_name}.onnx"
    path, metadata = export_onnx(
        task.plain_net,
        out,
        opset=int(options.opset),
        dynamo=bool(options.dynamo),
        trace_batch_size=int(options.trace_batch_size),
        parity_batch_size=int(options.parity_batch_size),
        seed=int(cfg.seed),
        model_name=str(cfg.run_name),
        config_yaml=OmegaConf.to_yaml(OmegaConf.create(checkpoint["uavloc"]["config"])),
        git_commit=checkpoint["uavloc"].get("git_commit") or git_commit(),
    )
    print(f"exported {path} (family {metadata.family}, parity max_abs {metadata.parity['max_abs']})")
    return path


@hydra.main(version_base="1.3", config_path="../configs", config_name="export")
def main(cfg: DictConfig) -> None:
    for noisy in ("onnxscript", "onnx_ir"):  # per-pass INFO lines of the torch.export-based exporter
        logging.getLogger(noisy).setLevel(logging.WARNING)
    run_cli(export, cfg)


if __name__ == "__main__":
    main()
