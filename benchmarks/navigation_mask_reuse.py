"""How good is a wall fit with another frame's masks? (issue 9, ``fill_dropped_frames``.)

    python benchmarks/navigation_mask_reuse.py --root data/nav_indoor_seed1 --room-seed 1 \
        --maskrcnn <map segmenter.onnx> --cache data/nav_indoor_seed1/cache/p2.pkl \
        --runtime-graph <live segmenter.onnx> [--step 6] [--erode 0 4 10]

A frame the live segmenter has no time for gets the structure masks of the last segmented frame,
one to three frames old, on its own depth. Here every ``--step``-th frame of the testing flight is
fitted to the map's structure (``Navigator.structure_point``) at its *true* pose, once with its own
masks and once with the masks of each of the 1-3 frames before it (eroded by each ``--erode``
value). At the true pose the fit should not move, so the offset it finds is its error. Reported:
mean, median and p90 of the offset length, and the share of the points that landed on the surface,
over the frames every variant could fit.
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
from datasets.synth.indoor import CLASSES  # noqa: E402
from uavloc.geometry import transform_points  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.frontend import SegmentFrontEnd, load_rgbd, read_rgbd_sequence  # noqa: E402
from uavloc.navigation.maps import build_global_map  # noqa: E402
from uavloc.navigation.pipeline import Navigator  # noqa: E402
from uavloc.navigation.realtime import CapturedFrame  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402

AGES = (0, 1, 2, 3)  # frames between the masks and the depth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    ap.add_argument("--runtime-graph", required=True, help="maskrcnn .onnx run live")
    ap.add_argument("--step", type=int, default=6, help="every n-th testing frame is scored")
    ap.add_argument("--erode", type=int, nargs="+", default=[0, 4, 10], help="erosions (px) to compare")
    ap.add_argument("--pixel-stride", type=int, default=2)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, _, camera, _ = room_segments(args)
    for f in mapping:  # the structure layer needs no descriptors; the matcher wants some
        f.descriptors = np.zeros((len(f), 4), np.float32)
    gmap = build_global_map(mapping, meta={"class_names": CLASSES})
    nav = Navigator(gmap, camera, T_BC_FORWARD, NavigationConfig())
    items, camera, scale = read_rgbd_sequence(Path(args.root) / "room000_testing")
    scored = list(range(max(AGES), len(items), args.step))
    needed = sorted({k - d for k in scored for d in AGES})
    live = SegmentFrontEnd.from_onnx(args.runtime_graph, camera, {"pixel_stride": args.pixel_stride})
    outputs = {k: live.masks(load_rgbd(items[k], scale)[0]) for k in needed}
    # the live stages on the stored segmenter outputs: "segment" frame k - d, then the fill stage
    # hands its structure masks to frame k, as in the loop
    current = [0]
    front = SegmentFrontEnd(lambda rgb: outputs[current[0]], camera, {"pixel_stride": args.pixel_stride},
                            live.class_names)  # fmt: skip
    fits: dict[tuple[int, int], dict] = {}  # (erosion, age) -> frame -> fit
    for erode in args.erode:
        segment, _ = front.stages(None, skip_labels=nav.structure_labels, reused_mask_erode_px=erode)
        for k in scored:
            rgb, depth = load_rgbd(items[k], scale)
            frame = CapturedFrame(items[k].t, rgb, depth)
            for d in AGES:
                if d == 0 and erode != args.erode[0]:
                    continue  # its own masks are never eroded
                current[0] = k - d
                _, out = segment(frame)
                if d:
                    _, out = front.fill_stage(frame)
                fit = _fit_at_truth(nav, front, out, frame, items[k].T_wc)
                if fit is not None:
                    fits.setdefault((erode, d), {})[k] = fit
    common = sorted(set.intersection(*(set(f) for f in fits.values())))  # frames every variant fitted
    rows = []
    for (erode, d), by_frame in sorted(fits.items(), key=lambda kv: (kv[0][1] > 0, kv[0][0], kv[0][1])):
        err = np.array([np.linalg.norm(by_frame[k][0]) for k in common])
        overlap = np.array([by_frame[k][1] for k in common])
        rows.append([("own masks" if d == 0 else f"{d} frame(s) old"), "-" if d == 0 else erode, len(err),
                     f"{err.mean():.3f}", f"{np.median(err):.3f}", f"{np.percentile(err, 90):.3f}",
                     f"{overlap.mean():.3f}"])  # fmt: skip
    print(f"room {args.root} (seed {args.room_seed}), live segmenter {Path(args.runtime_graph).name}, "
          f"{len(scored)} frames scored (every {args.step}th)")  # fmt: skip
    print_table(
        "Wall fit at the true pose: offset it finds (m; 0 is right)",
        ["masks", "erosion px", "frames", "mean", "median", "p90", "overlap"],
        rows,
    )


def _fit_at_truth(nav: Navigator, front: SegmentFrontEnd, out: tuple, frame, T_wc: np.ndarray):
    """(offset the wall fit finds at the true pose ``T_wc``, overlap) or None when it cannot fit."""
    segments = front.segments_from_masks(out, frame.rgb, frame.depth_m, frame.t)
    is_structure = np.isin(segments.labels, nav.structure_labels)
    if not is_structure.any():
        return None
    row: dict = {}
    point = nav.structure_point(segments, is_structure, T_wc, row)
    if point is None:
        return None
    point_w, seen_c, _ = point
    return point_w - transform_points(T_wc, seen_c[None])[0], row["structure_overlap"]


if __name__ == "__main__":
    main()
