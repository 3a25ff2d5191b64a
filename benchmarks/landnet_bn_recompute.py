"""BatchNorm statistics of a finished LandNet / PoseNet run recomputed over its whole training split.

A question behind issue 10: is the last checkpoint worse than ``best.ckpt`` because the BatchNorm
running statistics (a momentum-0.1 average of the last few augmented batches) are noisy, rather than
the weights? This rewrites the run's checkpoint with statistics averaged over one full pass of the
training approaches (``torch.optim.swa_utils.update_bn``, cumulative average), either as the
network sees them in training (``--frames augmented``) or without augmentation (``--frames clean``),
into ``logs/train/bn<frames>_<run>`` with the run's saved Hydra config, so ``landnet_heldout.py``
tests it like any run:

    .venv/bin/python benchmarks/landnet_bn_recompute.py --frames augmented bench36ap80coscam_seed1_landnet_synth
    .venv/bin/python benchmarks/landnet_heldout.py --root data/synth/landing_heldout12_seed1000 --tag bn \\
        --checkpoint last bench36ap80coscam_seed1_landnet_synth=LandNet bnaugmented_bench36ap80coscam_seed1_landnet_synth=LandNet-BN
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from datasets.landing.dataset import LandingFrames  # noqa: E402
from train.checkpoint import load_task  # noqa: E402
from train.run import build_datamodule  # noqa: E402
from uavloc.io_atomic import atomic_write  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def recompute(run: Path, frames: str, checkpoint: str, batch_size: int) -> Path:
    """Write ``bn<frames>_<run>`` holding ``run``'s ``checkpoint`` with recomputed BatchNorm statistics."""
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    datamodule = build_datamodule(cfg)
    task, ckpt = load_task(run / "checkpoints" / f"{checkpoint}.ckpt")
    augment = datamodule.augment if frames == "augmented" else None
    # Another sampling seed than training's, so the pass is not a replay of one training epoch.
    dataset = LandingFrames(
        datamodule.splits()["train"], datamodule.image_size, augment, datamodule.seed + 1, datamodule.runway
    )
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=True, num_workers=1)
    torch.optim.swa_utils.update_bn((batch["image"] for batch in loader), task.net)
    state = task.state_dict()
    ckpt["state_dict"] = {k: state[k] for k in ckpt["state_dict"]}
    out = run.parent / f"bn{frames}_{run.name}"
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    shutil.copytree(run / ".hydra", out / ".hydra", dirs_exist_ok=True)
    with atomic_write(out / "checkpoints" / f"{checkpoint}.ckpt", "wb") as handle:
        torch.save(ckpt, handle)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="finished runs under logs/train")
    ap.add_argument("--frames", choices=("augmented", "clean"), default="augmented")
    ap.add_argument("--checkpoint", choices=("best", "last"), default="last")
    ap.add_argument("--batch-size", type=int, default=32)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for name in args.runs:
        run = ROOT / "logs" / "train" / name
        if not (run / "checkpoints" / f"{args.checkpoint}.ckpt").is_file():
            raise SystemExit(
                f"{run}: no checkpoints/{args.checkpoint}.ckpt; pass a finished run of python -m train"
            )
        print(recompute(run, args.frames, args.checkpoint, args.batch_size), flush=True)


if __name__ == "__main__":
    main()
