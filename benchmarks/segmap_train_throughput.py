"""Training throughput of the SegMap descriptor: samples/s of full steps and peak memory.

    python benchmarks/segmap_train_throughput.py [--steps 10] [--batch 64] [--device cpu|cuda] [--segmappy]

A step is what ``SegMapTask`` does: forward, CE + weighted reconstruction BCE, backward, Adam. Data
time (augment + align + voxelise a batch from the synthetic set) is measured apart from it.
Default architecture: configs/experiment/segmap_synth.yaml (batch-norm convs); --segmappy drops
the conv batch-norm as segmappy has it. Peak memory: process max RSS (CPU) or
torch.cuda.max_memory_allocated (GPU).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

from benchmarks._common import machine, print_table  # noqa: E402
from datasets.segmap.datamodule import SegmentDataModule  # noqa: E402
from models import create_model  # noqa: E402
from train.tasks.segmap import weighted_reconstruction_bce  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--segmappy", action="store_true", help="no batch-norm after the convolutions")
    parser.add_argument("--data", default=str(ROOT / "data" / "synth" / "segments_seed0"))
    args = parser.parse_args()
    device = torch.device(args.device)
    dm = SegmentDataModule(
        root=args.data,
        synthesize_if_missing=True,
        batch_size=args.batch,
        num_workers=0,
        augment={"max_angle_rad": np.pi, "drop_max": 0.1, "cut_max": 0.5},
    )
    dm.setup()
    dataset = dm.dataset("train")
    net = (
        create_model("segmap_cnn", n_classes=dm.num_classes, conv_batchnorm=not args.segmappy)
        .to(device)
        .train()
    )
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    data_times, step_times = [], []
    for step in range(args.steps + 2):  # two warm-up steps
        start = time.perf_counter()
        batch = dataset.__getitems__(rng.choice(len(dataset), args.batch, replace=False).tolist())
        batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
        data_done = time.perf_counter()
        out = net(batch["voxels"], batch["scales"])
        loss = F.cross_entropy(out["logits"], batch["target"]) + 20.0 * weighted_reconstruction_bce(
            out["reconstruction_logits"], batch["voxels"], 0.9
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if device.type == "cuda":
            torch.cuda.synchronize()
        if step >= 2:
            data_times.append(data_done - start)
            step_times.append(time.perf_counter() - data_done)
    if device.type == "cuda":
        peak = f"{torch.cuda.max_memory_allocated() / 2**20:.0f} MiB (GPU)"
    else:
        peak = f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB (RSS)"
    step, data = float(np.median(step_times)), float(np.median(data_times))
    print_table(
        f"SegMap training throughput ({machine()}; torch threads {torch.get_num_threads()})",
        [
            "device",
            "conv BN",
            "batch",
            "train samples/s",
            "data samples/s (1 worker)",
            "ms/step",
            "peak memory",
        ],
        [
            [
                args.device,
                not args.segmappy,
                args.batch,
                args.batch / step,
                args.batch / data,
                1000 * step,
                peak,
            ]
        ],
    )


if __name__ == "__main__":
    main()
