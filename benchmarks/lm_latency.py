"""Latency of one JNGO LM iteration (normal equations + solve + update), beside papers/000 Table 3.

    python benchmarks/lm_latency.py [--sizes 128 256 512] [--hypotheses 1 32 100] [--anchors 500]

PyTorch on CPU (float32, torch threads = cores), the runtime's numba kernel (``uavloc.localization
.kernels``: the whole inner loop fused) and its vectorised numpy fallback (numba absent), random unit
features with C=32 channels. The
paper's figures (their machine): ONNX Runtime 14.9 / 10.4 / 8.8 ms, C++ reference 8.44 / 8.35 /
8.27 ms at 512 / 256 / 128 px. Median over ``--repeats`` after warm-up.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from models.lm import JNGO, LevelInputs  # noqa: E402
from models.pose_sampling import rotation_aware_hypotheses  # noqa: E402
from uavloc.localization.jngo import JNGO as NumpyJNGO  # noqa: E402
from uavloc.localization.jngo import LevelMaps  # noqa: E402

PAPER = {512: (14.9, 8.44), 256: (10.4, 8.35), 128: (8.8, 8.27)}


def problem(size: int, m: int, n: int, c: int):
    g = torch.Generator().manual_seed(0)
    features = torch.nn.functional.normalize(torch.randn(1, c, size, size, generator=g), dim=1)
    level = LevelInputs(
        features,
        torch.rand(1, 1, size, size, generator=g),
        torch.nn.functional.normalize(torch.randn(1, n, c, generator=g), dim=-1),
        torch.ones(1, n),
        torch.tensor([[size * 0.8, size * 0.8, size / 2 - 0.5, size / 2 - 0.5]]),
    )
    anchors = torch.cat([torch.rand(1, n, 2, generator=g) * 200 - 100, torch.zeros(1, n, 1)], -1)
    T = torch.eye(4)[None]
    T[0, :3, :3] = torch.diag(torch.tensor([1.0, -1.0, -1.0]))  # looking straight down
    T[0, 2, 3] = 300.0
    yaws = [0.0] + [float(a) for a in torch.linspace(-9, 9, max(m - 1, 1))][: m - 1]
    hyps = rotation_aware_hypotheses(T, yaw_offsets_deg=yaws)
    return level, anchors, hyps


def median_ms(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000 * sorted(times)[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512])
    parser.add_argument("--hypotheses", type=int, nargs="+", default=[1, 32, 100])
    parser.add_argument("--anchors", type=int, default=500)
    parser.add_argument("--channels", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    lm, lm_np = JNGO().eval(), NumpyJNGO()
    rows = []
    for size in args.sizes:
        for m in args.hypotheses:
            level, anchors, T = problem(size, m, args.anchors, args.channels)
            args_np = (
                level.query_features[0].permute(1, 2, 0).numpy(), level.query_confidence[0, 0].numpy(),
                level.ref_features[0].numpy(), level.ref_confidence[0].numpy(), level.intrinsics[0].numpy(),
            )  # fmt: skip
            level_np, level_plain = LevelMaps(*args_np), LevelMaps(*args_np, fused=False)
            anchors_np, T_np = anchors[0].numpy(), T[0].double().numpy()
            with torch.no_grad():
                t_torch = median_ms(lambda: lm.step(level, anchors, T), args.repeats)  # noqa: B023
            t_kernel = median_ms(lambda: lm_np.step(level_np, anchors_np, T_np), args.repeats)  # noqa: B023
            t_numpy = median_ms(lambda: lm_np.step(level_plain, anchors_np, T_np), args.repeats)  # noqa: B023
            onnx, cpp = PAPER.get(size, ("-", "-"))
            rows.append([size, m, args.anchors, t_torch, t_kernel, t_numpy, onnx, cpp])
    print_table(
        f"JNGO: one LM iteration, CPU float32 ({machine()}; torch threads {torch.get_num_threads()})",
        [
            "image px",
            "hypotheses M",
            "anchors N",
            "PyTorch ms/iter",
            "runtime numba ms/iter",
            "runtime numpy ms/iter",
            "paper ONNX RT ms",
            "paper C++ ms",
        ],
        rows,
    )


if __name__ == "__main__":
    main()
