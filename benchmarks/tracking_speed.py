"""Tracker update time per frame for 1-50 targets (ByteTrack, BoT-SORT without and with GMC).

    python benchmarks/tracking_speed.py [--frames 300]

Synthetic targets move on straight lines with 1-px detection jitter, scores 0.3-0.95, 5% misses.
"BoT-SORT + GMC" also runs sparse-flow camera-motion compensation on a 640x512 textured frame
(its cost is independent of the number of targets). Issue goal: well under 1 ms for one target.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.tracking import make_tracker  # noqa: E402
from uavloc.tracking.config import BotSortConfig  # noqa: E402


def scene(n: int, frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform([20, 20], [600, 490], (n, 2))
    v = rng.uniform(-2, 2, (n, 2))
    wh = rng.uniform(3, 25, (n, 2))
    for f in range(frames):
        c = p0 + v * f + rng.normal(0, 1, (n, 2))
        keep = rng.random(n) > 0.05
        b = np.column_stack([c - wh / 2, c + wh / 2])[keep]
        yield b, rng.uniform(0.3, 0.95, len(b))


def time_tracker(tracker, n: int, frames: int, image=None) -> float:
    ts = []
    for b, s in scene(n, frames):
        t0 = time.perf_counter()
        tracker.update(b, s, image=image)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts[10:]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    import cv2

    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur((rng.random((512, 640)) * 255).astype(np.uint8), (0, 0), 2)
    image = cv2.cvtColor(tex, cv2.COLOR_GRAY2RGB)
    rows = []
    for n in (1, 2, 5, 10, 20, 50):
        bt = time_tracker(make_tracker("bytetrack"), n, args.frames)
        bs = time_tracker(make_tracker(BotSortConfig(gmc_method="none")), n, args.frames)
        bg = time_tracker(make_tracker("botsort"), n, min(args.frames, 100), image=image)
        rows.append([n, round(bt, 3), round(bs, 3), round(bg, 2)])
    print(f"machine: {machine()}")
    print_table(
        "Median tracker update per frame (ms)",
        ["targets", "ByteTrack", "BoT-SORT (no GMC)", "BoT-SORT + GMC 640x512"],
        rows,
    )


if __name__ == "__main__":
    main()
