"""Runtime segmenter graphs against a reference graph of the same checkpoint: time and detections kept.

    python benchmarks/maskrcnn_graph_agreement.py <reference.onnx> <other.onnx> [...]
        [--frames data/nav_indoor/room000_testing] [--every 10] [--threads 1] [--both-resizes]

A test-time setting baked into a graph (``export.inference.*``: fewer RPN proposals, another
score cut) is only worth its milliseconds if the runtime still gets the same instances. Each graph
runs through ``uavloc.instseg.segmenter.InstanceSegmenter`` (score >= 0.5, masks pasted) on every
``--every``-th frame of an RGB-D sequence; reported: ms per frame (wall, after a warm-up),
detections per frame, and how many of the reference graph's detections the graph returns too
(same label, every box edge within ``--box-px``). ``--both-resizes`` also runs every graph with its
own in-graph resize (``InstanceSegmenter(resize_outside=False)``; the runtime shrinks a larger
image with OpenCV first by default).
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
from uavloc.instseg.segmenter import Detections, InstanceSegmenter  # noqa: E402
from uavloc.navigation.frontend import load_rgbd, read_rgbd_sequence  # noqa: E402


def kept(reference: list[Detections], other: list[Detections], box_px: float) -> tuple[int, int]:
    """(reference detections the other graph also returns, all reference detections)."""
    hit = total = 0
    for a, b in zip(reference, other):
        total += len(a)
        if len(a) == 0 or len(b) == 0:
            continue
        close = np.abs(a.boxes[:, None, :] - b.boxes[None, :, :]).max(axis=2) <= box_px
        same = a.labels[:, None] == b.labels[None, :]
        hit += int(np.any(close & same, axis=1).sum())
    return hit, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graphs", nargs="+", help="the reference graph first")
    ap.add_argument("--frames", default="data/nav_indoor/room000_testing", help="RGB-D sequence folder")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--box-px", type=float, default=2.0)
    ap.add_argument("--both-resizes", action="store_true", help="also each graph with its in-graph resize")
    args = ap.parse_args()
    items, _, scale = read_rgbd_sequence(args.frames)
    images = [load_rgbd(it, scale)[0] for it in items[:: args.every]]
    print(f"machine: {machine()}; {len(images)} frames of {args.frames}, {args.threads} thread(s)")
    rows, reference = [], None
    runs = [
        (path, outside)
        for path in args.graphs
        for outside in ([True, False] if args.both_resizes else [True])
    ]
    for path, outside in runs:
        seg = InstanceSegmenter(path, intra_op_threads=args.threads, resize_outside=outside)
        for image in images[:3]:
            seg(image)
        start = time.perf_counter()
        dets = [seg(image) for image in images]
        ms = 1000.0 * (time.perf_counter() - start) / len(images)
        reference = dets if reference is None else reference
        hit, total = kept(reference, dets, args.box_px)
        rows.append(
            [
                Path(path).name + ("" if outside else " (in-graph resize)"),
                f"{ms:.1f}",
                f"{np.mean([len(d) for d in dets]):.2f}",
                f"{hit} / {total}",
            ]
        )
    print_table(
        "Runtime graphs against the first",
        ["graph", "ms / frame", "detections / frame", "reference detections kept"],
        rows,
    )


if __name__ == "__main__":
    main()
