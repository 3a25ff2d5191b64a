"""How far the segment loop's landmark points are from the truth, by shape overlap and by how far
off the predicted pose is (issue 9: why a weak segmenter made the EKF diverge).

    python benchmarks/navigation_measurements.py [--maskrcnn maskrcnn.onnx] [--cache segments.pkl]

Same rendered room, flights and front end as ``navigation_indoor.py`` (and the same ``--cache``).
Each testing frame is placed with its true camera pose moved by ``N(0, offset)`` per axis (a
stand-in for the EKF prediction), matched with oracle descriptors, and measured by
``Navigator.measured_points``. The error of a match is the distance between its measured world
point and the true world position of the same camera-frame point. Rows: overlap bins (the share of
the match's points on its map segment, what ``min_overlap`` gates) per offset.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from benchmarks.navigation_indoor import add_room_args, describe, room_segments  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.maps import build_global_map, local_map  # noqa: E402
from uavloc.navigation.pipeline import Navigator  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402

BINS = [(0.0, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 1.01)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    ap.add_argument("--offsets", type=float, nargs="+", default=[0.05, 0.1, 0.3])
    ap.add_argument(
        "--iterations", type=int, default=NavigationConfig().refine_iterations, help="refine_iterations"
    )
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, testing, camera, _ = room_segments(args)
    describe(mapping, "oracle")
    describe(testing, "oracle")
    gmap = build_global_map(mapping)
    nav = Navigator(gmap, camera, T_BC_FORWARD, NavigationConfig(refine_iterations=args.iterations))
    rows = []
    for offset in args.offsets:
        rng = np.random.default_rng(0)
        err, overlap, correct = [], [], []
        for f in testing:
            if len(f) == 0:
                continue
            T_pred = f.T_wc.copy()
            T_pred[:3, 3] += rng.normal(0.0, offset, 3)
            local = local_map(f, T_pred)
            m = nav.matcher.match(local)
            if len(m) == 0:
                continue
            points_w, seen_c, ov = nav.measured_points(local, m)
            truth = seen_c @ f.T_wc[:3, :3].T + f.T_wc[:3, 3]
            err.append(np.linalg.norm(points_w - truth, axis=1))
            overlap.append(ov)
            correct.append(f.instance_ids[m.local] == gmap.ids[m.map])
        err, overlap, correct = (np.concatenate(x) for x in (err, overlap, correct))
        for lo, hi in BINS:
            sel = (overlap >= lo) & (overlap < hi)
            if sel.any():
                rows.append([offset, f"{lo:.1f}-{min(hi, 1.0):.1f}", int(sel.sum()), float(np.median(err[sel])),
                             float(np.percentile(err[sel], 90)), f"{correct[sel].mean():.2f}"])  # fmt: skip
        print(f"offset {offset} m: median error of all matches {np.median(err):.3f} m")
    print_table(
        f"Landmark point error by overlap, {'Mask R-CNN' if args.maskrcnn else 'ground-truth'} masks, oracle descriptors",
        ["pose offset m (per axis)", "overlap", "matches", "error median m", "error p90 m", "same instance"],
        rows,
    )  # fmt: skip


if __name__ == "__main__":
    main()
