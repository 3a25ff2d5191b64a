"""Hidden units of the LandNet / PoseNet pose heads that are never active on the training frames.

A question behind issue 10: a PoseNet run that sat at the mean position for ten epochs (docs/landnet.md
"A second seed on 59 approaches") had almost every hidden unit of its position head below zero on
every frame. Behind a ReLU such a unit passes no gradient and cannot come back; behind GELU or leaky
ReLU (``model.net.head_activation``) it still learns. This counts, per head, the units whose
pre-activation (the first linear layer's output) is <= 0 on every one of ``--frames`` clean training
frames, and the share of (frame, unit) pairs above zero. ``--checkpoint init`` counts the same on the
run's network as built before training (its model config, seeded with the run's seed), the reference
for how many units a head starts with below zero:

    .venv/bin/python benchmarks/landnet_dead_units.py bench72ap38coscam_seed1_posenet_synth \\
        bench72ap38coscam_seed1_landnet_synth --checkpoint best
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
from hydra.utils import instantiate  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402
from torch import nn  # noqa: E402

from benchmarks._common import machine, print_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HEADS = ("position_head", "orientation_head")


@torch.no_grad()
def head_unit_census(
    net: nn.Module, images: torch.Tensor, batch_size: int = 32
) -> dict[str, dict[str, float]]:
    """Per pose head: hidden units, units never above zero on ``images``, share of active (frame, unit) pairs."""
    pre: dict[str, list[torch.Tensor]] = {head: [] for head in HEADS}
    hooks = [
        getattr(net, head)[0].register_forward_hook(lambda _m, _i, out, head=head: pre[head].append(out))
        for head in HEADS
    ]
    was_training = net.training
    net.eval()
    try:
        for start in range(0, len(images), batch_size):
            net(images[start : start + batch_size])
    finally:
        for hook in hooks:
            hook.remove()
        net.train(was_training)
    census = {}
    for head, outs in pre.items():
        active = torch.cat(outs) > 0  # (frames, units)
        census[head] = {
            "units": active.shape[1],
            "never_active": int((~active.any(0)).sum()),
            "active_share": float(active.float().mean()),
        }
    return census


def clean_training_frames(run: Path, frames: int, seed: int) -> torch.Tensor:
    """``frames`` unaugmented images drawn at random from the run's training approaches."""
    from datasets.landing.dataset import LandingFrames
    from train.run import build_datamodule

    datamodule = build_datamodule(OmegaConf.load(run / ".hydra" / "config.yaml"))
    dataset = LandingFrames(
        datamodule.splits()["train"], datamodule.image_size, None, datamodule.seed, datamodule.runway
    )
    pick = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(seed))[:frames]
    return torch.stack([dataset[int(i)]["image"] for i in pick])


def main() -> None:
    from train.checkpoint import load_task

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="finished LandNet / PoseNet runs under logs/train")
    ap.add_argument("--checkpoint", choices=("best", "last", "init"), default="best")
    ap.add_argument("--frames", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for name in args.runs:
        run = ROOT / "logs" / "train" / name
        path = run / "checkpoints" / ("best.ckpt" if args.checkpoint == "init" else f"{args.checkpoint}.ckpt")
        if not path.is_file() or not (run / ".hydra" / "config.yaml").is_file():
            raise SystemExit(
                f"{run}: no {path.relative_to(run)} or .hydra/config.yaml; pass a run of python -m train"
            )
        task, ckpt = load_task(path)
        if args.checkpoint == "init":
            config = ckpt["uavloc"]["config"]
            torch.manual_seed(int(config.get("seed", 0)))
            task = instantiate(OmegaConf.create(config["model"]), _convert_="all")
        if not all(hasattr(task.net, head) for head in HEADS):
            raise SystemExit(
                f"{path}: not a LandNet / PoseNet checkpoint (no position_head / orientation_head)"
            )
        census = head_unit_census(task.net, clean_training_frames(run, args.frames, args.seed))
        activation = type(task.net.position_head[1]).__name__
        for head in HEADS:
            c = census[head]
            rows.append(
                [name, activation, head, c["units"], c["never_active"], f"{100 * c['active_share']:.1f} %"]
            )
    print(
        f"# {machine()}; {args.checkpoint} checkpoints, {args.frames} clean training frames (seed {args.seed})"
    )
    print_table(
        "Pose-head hidden units never above zero",
        ["run", "activation", "head", "units", "never active", "active (frame, unit)"],
        rows,
    )


if __name__ == "__main__":
    main()
