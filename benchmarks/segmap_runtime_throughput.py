"""Runtime throughput of SegMap descriptors: segments per second at batch 1 and batch 256.

    python benchmarks/segmap_runtime_throughput.py --model logs/export/demo/demo.onnx [--points 1000]

Times the runtime's whole path (PCA alignment + voxelisation, numba or with UAVLOC_NO_NUMBA=1 numpy, then onnxruntime) and the
two parts separately, over synthetic segments of about ``--points`` points each. Median of
``--repeats`` runs after one warm-up.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.segments.descriptor import SegmentDescriber  # noqa: E402
from uavloc.segments.segmappy_io import flatten_segments  # noqa: E402


def random_segments(n: int, points: int, seed: int = 0) -> list[np.ndarray]:
    """Box-like point clouds of 1-8 m with ``points`` points each (size does not change the CNN's cost)."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, size=(points, 3)) * rng.uniform(0.5, 4.0, size=3) for _ in range(n)]


def median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--points", type=int, default=1000, help="points per segment")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--threads", type=int, default=None, help="onnxruntime intra-op threads (default: all)"
    )
    args = parser.parse_args()
    rows = []
    for batch in (1, 256):
        describer = SegmentDescriber(args.model, batch_size=batch, intra_op_threads=args.threads)
        segments = random_segments(batch, args.points)
        points, offsets = flatten_segments(segments)
        grids, scales = describer.prepare(points, offsets)
        t_all = median_time(partial(describer.describe, segments), args.repeats)
        t_prep = median_time(partial(describer.prepare, points, offsets), args.repeats)
        t_onnx = median_time(partial(describer.model.run, voxels=grids, scales=scales), args.repeats)
        rows.append(
            [
                batch,
                args.points,
                batch / t_all,
                1000 * t_all / batch,
                1000 * t_prep / batch,
                1000 * t_onnx / batch,
            ]
        )
    print_table(
        f"SegMap runtime throughput ({Path(args.model).name}; onnxruntime CPU; {machine()})",
        ["batch", "points/segment", "segments/s", "ms/segment", "voxelise ms/seg", "onnx ms/seg"],
        rows,
    )


if __name__ == "__main__":
    main()
