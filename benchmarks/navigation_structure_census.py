"""Which segments a frame sees could serve as landmarks, per class (issue 9: why the walls are fitted
instead of matched).

    python benchmarks/navigation_structure_census.py --root data/nav_indoor_seed1 --room-seed 1 \
        --maskrcnn maskrcnn.onnx --cache data/nav_indoor_seed1/cache/p2.pkl

Same rendered room, flights and front end as ``navigation_indoor.py`` (and the same ``--cache``).
Every testing frame is placed with its *true* pose, so nothing here depends on the filter. Per class
of the segmenter: the segments seen, the share whose object is in the map (known instance id),
the share of those whose map centroid lies within the matcher's centroid gate
(``MatchConfig.max_centroid_m``) of the frame's centroid, and the share that would pass the shape
check (``min_overlap`` of their points with the nearest map point on their own map segment, within
``refine_max_nn_m``), the two checks a correct match must pass before it updates the filter.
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
from datasets.synth.indoor import CLASSES  # noqa: E402
from uavloc.geometry import transform_points  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.maps import build_global_map  # noqa: E402
from uavloc.navigation.pipeline import Navigator  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, testing, camera, _ = room_segments(args)
    describe(mapping, "oracle")
    gmap = build_global_map(mapping)
    cfg = NavigationConfig(structure_classes=())  # every class as a segment, as before the fit
    nav = Navigator(gmap, camera, T_BC_FORWARD, cfg)
    row_of = {int(i): j for j, i in enumerate(gmap.ids)}
    counts: dict[int, np.ndarray] = {}  # label -> [seen, in map, in gate, shape ok]
    for f in testing:
        for s in range(len(f)):
            c = counts.setdefault(int(f.labels[s]), np.zeros(4, dtype=np.int64))
            c[0] += 1
            j = row_of.get(int(f.instance_ids[s]))
            if j is None or f.instance_ids[s] < 0:
                continue
            c[1] += 1
            pts = transform_points(f.T_wc, f.segment(s))
            c[2] += int(np.linalg.norm(pts.mean(0) - gmap.centroids[j]) <= cfg.match.max_centroid_m)
            on, _ = nav._on_target(pts, np.full(len(pts), j), cfg.refine_max_nn_m)
            c[3] += int(on.mean() >= cfg.min_overlap)
    total = sum(c[0] for c in counts.values())
    rows = []
    for label in sorted(counts):
        seen, known, gate, shape = counts[label]
        name = CLASSES[label] if 0 <= label < len(CLASSES) else str(label)
        rows.append([name, seen, f"{seen / total:.2f}", f"{known / max(seen, 1):.2f}",
                     f"{gate / max(known, 1):.2f}", f"{shape / max(known, 1):.2f}"])  # fmt: skip
    print_table(
        f"Segments of the testing flight at the true pose ({len(testing)} frames, {total} segments, map of "
        f"{len(gmap)} segments); shares of the segments in the map",
        [
            "class",
            "segments",
            "share of all",
            "in the map",
            "within the centroid gate",
            "pass the shape check",
        ],
        rows,
    )


if __name__ == "__main__":
    main()
