"""What descriptor reuse across frames costs in retrieval, and what it saves in SegMap calls (issue 9).

    python benchmarks/descriptor_reuse_retrieval.py --model <segmap.onnx> --maskrcnn <segmenter.onnx>
        --cache data/nav_indoor/cache/p2.pkl [--steps 1 2 3] [--ages 0.2 0.5]

The rendered room's mapping flight gives the global map (SegMap descriptors of its segments, as in
navigation_realtime.py); the testing flight's segments (the same segmenter, cached) are described
either afresh in every frame or with ``uavloc.navigation.descriptor_reuse.ReusingDescriber``.
Reported per frame step (1 = every frame at 30 Hz, 2 = every other one, as when the real-time loop
drops frames) and reuse age: recall@k of the descriptor KD-tree (the segment's true map object
among its k nearest map descriptors; segments whose instance is in the map) and the share of
segments the CNN had to describe. The filter is left out on purpose: with few accepted updates
per flight its RMSE depends on which frames get through more than on the descriptors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from benchmarks.navigation_indoor import add_room_args, room_segments  # noqa: E402
from uavloc.navigation.descriptor_reuse import DescriptorReuseConfig, ReusingDescriber  # noqa: E402
from uavloc.navigation.maps import build_global_map, descriptor_rotation  # noqa: E402
from uavloc.segments.descriptor import DescriptorIndex, SegmentDescriber  # noqa: E402


def recall_at_k(
    index: DescriptorIndex, map_ids: np.ndarray, frames, descriptors, k: int
) -> tuple[float, int]:
    """Share of segments (with a known instance that is in the map) whose map object is among the k nearest."""
    hit = total = 0
    for frame, desc in zip(frames, descriptors):
        known = np.isin(frame.instance_ids, map_ids)
        if not known.any():
            continue
        _, _, nearest = index.query(desc[known], k=k)
        hit += int(np.sum(np.any(nearest == frame.instance_ids[known][:, None], axis=1)))
        total += int(known.sum())
    return hit / max(total, 1), total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    ap.add_argument("--model", required=True, help="segmap .onnx")
    ap.add_argument("--steps", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--ages", type=float, nargs="+", default=[0.2, 0.5], help="descriptor_reuse.max_age_s")
    ap.add_argument("--k", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, testing, camera, _ = room_segments(args)
    describer = SegmentDescriber(args.model)
    # world-oriented points (descriptor_frame "world"); the testing flight with its reference attitude
    for f in mapping:
        f.descriptors = describer.describe(f.segments(descriptor_rotation("world", f.T_wc)))
    gmap = build_global_map(mapping)
    index = DescriptorIndex(gmap.descriptors, gmap.ids)
    fresh = [describer.describe(f.segments(descriptor_rotation("world", f.T_wc))) for f in testing]
    rows = []
    for step in args.steps:
        frames = testing[::step]
        r, n = recall_at_k(index, gmap.ids, frames, fresh[::step], args.k)
        total = sum(len(f) for f in frames)
        rows.append([step, "off", f"{r:.3f}", n, f"{total} / {total}"])
        for age in args.ages:
            reuse = ReusingDescriber(
                describer.describe, camera.K, DescriptorReuseConfig(enabled=True, max_age_s=age)
            )
            descs = [reuse(f, descriptor_rotation("world", f.T_wc)) for f in frames]
            r, n = recall_at_k(index, gmap.ids, frames, descs, args.k)
            rows.append([step, f"{age:g} s", f"{r:.3f}", n, f"{reuse.computed} / {total}"])
    print_table(
        f"Descriptor retrieval on the testing flight, map of {len(gmap)} segments, recall@{args.k}",
        ["frame step", "reuse (max age)", f"recall@{args.k}", "segments scored", "described / all segments"],
        rows,
    )


if __name__ == "__main__":
    main()
