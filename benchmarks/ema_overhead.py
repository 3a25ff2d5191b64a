"""What ``callbacks=ema`` adds to a training step: the weight-average update against the step itself.

    nice -n 5 .venv/bin/python benchmarks/ema_overhead.py --threads 1 [--device cuda]

For each model (the CPU-sized LandNet and PoseNet of ``landnet_compare.py``'s defaults, 64x96,
batch 16) times, in alternating rounds so that the box's drift hits both alike, a training step
(forward, loss, backward, AdamW) and the update ``callbacks=ema`` runs after it: the same
``AveragedModel.update_parameters`` call Lightning's ``WeightAveraging`` makes, with
``EMAWeights``' warm-up decay. The loss is a plain L1 on random targets; the step's cost is the
network's, not the loss's.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.optim.swa_utils import AveragedModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import machine, print_table  # noqa: E402
from models.landnet import LandNet  # noqa: E402
from models.posenet import PoseNet  # noqa: E402
from train.callbacks.ema_weights import EMAWeights  # noqa: E402


def models(size: tuple[int, int]) -> dict[str, torch.nn.Module]:
    """The two models of landnet_compare.py at its default sizes."""
    return {
        "LandNet (stem/width 32, 192/3)": LandNet(
            image_size=size, stem_channels=32, cnn_width=32, stage_blocks=(2, 2, 2, 1),
            embed_dim=192, num_heads=3, head_hidden=256,
        ),
        "PoseNet (ResNet-18)": PoseNet(image_size=size, backbone="resnet18", head_hidden=256),
    }  # fmt: skip


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def measure(net: torch.nn.Module, args: argparse.Namespace, device: torch.device) -> dict[str, float]:
    """Median ms of one training step and of one EMA update, over ``--rounds`` rounds."""
    net = net.to(device).train()
    optimizer = torch.optim.AdamW(net.parameters(), lr=1e-4, weight_decay=5e-4)
    ema = EMAWeights()
    average = AveragedModel(net, device=device, use_buffers=True, multi_avg_fn=ema._update)
    g = torch.Generator().manual_seed(0)
    image = torch.rand(args.batch_size, 3, *args.size, generator=g).to(device)
    position = torch.randn(args.batch_size, 3, generator=g).to(device)
    quaternion = torch.nn.functional.normalize(torch.randn(args.batch_size, 4, generator=g), dim=1).to(device)

    def step() -> None:
        out = net(image)
        loss = (out["position"] - position).abs().mean() + (out["quaternion"] - quaternion).abs().mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    def timed(fn) -> float:
        sync(device)
        start = time.perf_counter()
        for _ in range(args.steps):
            fn()
        sync(device)
        return 1000 * (time.perf_counter() - start) / args.steps

    for _ in range(args.warmup):  # first copy, allocator and kernels warm
        step()
        average.update_parameters(net)
    step_ms, update_ms = [], []
    for _ in range(args.rounds):
        step_ms.append(timed(step))
        update_ms.append(timed(lambda: average.update_parameters(net)))
    n_params = sum(p.numel() for p in net.parameters())
    return {"params": n_params, "step": float(np.median(step_ms)), "update": float(np.median(update_ms))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=(64, 96), metavar=("H", "W"))
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--steps", type=int, default=10, help="steps (or updates) per timed round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=3)
    args = ap.parse_args()
    args.size = tuple(args.size)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    device = torch.device(args.device)
    rows = []
    for name, net in models(args.size).items():
        r = measure(net, args, device)
        rows.append(
            [name, f"{r['params'] / 1e6:.1f} M", f"{r['step']:.1f}", f"{r['update']:.2f}",
             f"{100 * r['update'] / r['step']:.1f} %"]
        )  # fmt: skip
    print_table(
        f"EMA update against a training step, {args.size[0]}x{args.size[1]}, batch {args.batch_size}, "
        f"{args.device}, {args.threads} thread(s), median of {args.rounds} rounds of {args.steps}; {machine()}",
        ["model", "parameters", "training step (ms)", "EMA update (ms)", "update / step"],
        rows,
    )


if __name__ == "__main__":
    main()
