"""Segment extraction time per 640x480 frame (mask + depth + K -> coloured world segments, voxel 0.05 m).

    python benchmarks/maskrcnn_extraction.py [--instances 5 10 20] [--repeats 20] [--strides 1 2 3]

Runs `uavloc.segments.extraction.extract_segments` on the real TUM RGB-D frame (640x480, depth
scale 5000) with K instance masks drawn at random (rectangles and ellipses of 1-10 % of the image,
overlapping like Mask R-CNN's), one random camera pose; the thesis settings (score >= 0.5, >= 900
points, 0.05 m voxels, People dropped). Prints median ms per frame and the segments kept; for each
``pixel_stride`` above 1, how many of the full-resolution voxels it keeps and how far the segment
centroids move (the price of the speed-up).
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
    p.add_argument("--strides", type=int, nargs="+", default=[1, 2])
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
        full = None
        for stride in a.strides:
            cfg = ExtractionConfig(pixel_stride=stride)
            times = []
            for _ in range(a.repeats):
                start = time.perf_counter()
                segs = extract_segments(masks, labels, scores, depth, K_TUM, T_wc, rgb, cfg, CLASSES)
                times.append(1000 * (time.perf_counter() - start))
            if full is None:
                full = segs
            kept, shift = _agreement(full, segs, cfg.voxel_m)
            rows.append([n, stride, int(masks.sum()), len(segs), sum(len(s.points_world) for s in segs),
                         kept, shift, float(np.median(times)), float(np.min(times))])  # fmt: skip
    print_table(
        f"Segment extraction per {w}x{h} frame (real TUM depth, voxel 0.05 m, >= 900 points); {machine()}",
        ["instances", "pixel stride", "mask pixels", "segments kept", "voxel points",
         "full-res voxels kept", "centroid shift mm (max)", "ms median", "ms min"],
        rows,
    )  # fmt: skip


def _agreement(full: list, segs: list, voxel_m: float) -> tuple[float, float]:
    """Fraction of the full-resolution voxel cells still occupied, and the largest centroid move (mm)."""
    by_instance = {s.instance: s for s in segs}
    hit = total = 0
    shift = 0.0
    for s in full:
        cells = {tuple(c) for c in np.floor(s.points_world / voxel_m).astype(np.int64)}
        other = by_instance.get(s.instance)
        total += len(cells)
        if other is None:
            continue
        hit += len(cells & {tuple(c) for c in np.floor(other.points_world / voxel_m).astype(np.int64)})
        shift = max(shift, 1000 * float(np.linalg.norm(other.centroid_world - s.centroid_world)))
    return hit / max(total, 1), shift


if __name__ == "__main__":
    main()
