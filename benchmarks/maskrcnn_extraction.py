"""Segment extraction time per 640x480 frame (mask + depth + K -> coloured world segments, voxel 0.05 m).

    python benchmarks/maskrcnn_extraction.py [--instances 5 10 20] [--repeats 20]

Runs `uavloc.segments.extraction.extract_segments` on the real TUM RGB-D frame (640x480, depth
scale 5000) with K instance masks drawn at random (rectangles and ellipses of 1-10 % of the image,
overlapping like Mask R-CNN's), one random camera pose; the thesis settings (score >= 0.5, >= 900
points, 0.05 m voxels, People dropped). Prints median ms per frame and the segments kept.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.instseg.rgbd_io import read_depth_png, read_rgb  # noqa: E402
from uavloc.segments.extraction import ExtractionConfig, extract_segments  # noqa: E402

CLASSES = ["Box", "Building", "Computer", "Table", "Chair", "People", "Other"]
K_TUM = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def random_masks(n: int, h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    masks = np.zeros((n, h, w), np.uint8)
    for k in range(n):
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        a, b = int(rng.integers(20, 120)), int(rng.integers(20, 100))
        if k % 2:
            cv2.ellipse(masks[k], (cx, cy), (a, b), float(rng.uniform(0, 180)), 0, 360, 1, -1)
        else:
            cv2.rectangle(masks[k], (cx - a, cy - b), (cx + a, cy + b), 1, -1)
    return masks.astype(bool)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--instances", type=int, nargs="+", default=[5, 10, 20])
    p.add_argument("--repeats", type=int, default=20)
    a = p.parse_args()
    frames = ROOT.parent / "shared" / "data" / "rgbd_frames"
    rgb = read_rgb(frames / "TUM_color.png")
    depth = read_depth_png(frames / "TUM_depth.png", 5000.0)
    h, w = depth.shape
    rng = np.random.default_rng(0)
    T_wc = np.eye(4)
    T_wc[:3, 3] = [1.0, 2.0, 1.5]
    rows = []
    for n in a.instances:
        masks = random_masks(n, h, w, rng)
        labels = rng.integers(0, len(CLASSES), n)
        scores = rng.uniform(0.3, 1.0, n)
        times = []
        for _ in range(a.repeats):
            start = time.perf_counter()
            segs = extract_segments(
                masks, labels, scores, depth, K_TUM, T_wc, rgb, ExtractionConfig(), CLASSES
            )
            times.append(1000 * (time.perf_counter() - start))
        pixels = int(masks.sum())
        rows.append(
            [
                n,
                pixels,
                len(segs),
                sum(len(s.points_world) for s in segs),
                float(np.median(times)),
                float(np.min(times)),
            ]
        )
    print_table(
        f"Segment extraction per {w}x{h} frame (real TUM depth, voxel 0.05 m, >= 900 points); {machine()}",
        ["instances", "mask pixels", "segments kept", "voxel points", "ms median", "ms min"],
        rows,
    )


if __name__ == "__main__":
    main()
