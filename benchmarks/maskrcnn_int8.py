"""Dynamic int8 (``uavloc quantize --dynamic``) against the float Mask R-CNN-lite graph: test mAP and ms.

    python benchmarks/maskrcnn_int8.py <float.onnx> [more float.onnx] [--data data/bench/indoor_160]
        [--out-dir logs/bench_maskrcnn/export] [--frames data/nav_indoor/room000_testing] [--every 5]

Each float graph is quantised (MatMul/Gemm weights to int8; written beside it as ``*_int8.onnx``),
then both are scored on the test split of ``--data`` (pycocotools segm/bbox mAP through the runtime
segmenter, every detection) and timed on every ``--every``-th frame of an RGB-D sequence (one
onnxruntime thread, the runtime's resize and paste, score >= 0.5), alternating float and int8 so a
change of the box's speed hits both.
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
from benchmarks.maskrcnn_compare import onnx_map  # noqa: E402
from benchmarks.maskrcnn_graph_agreement import kept  # noqa: E402
from uavloc.instseg.rgbd_io import read_rgb  # noqa: E402
from uavloc.instseg.segmenter import InstanceSegmenter  # noqa: E402
from uavloc.navigation.frontend import read_rgbd_sequence  # noqa: E402
from uavloc.quantize import quantize_dynamic_model  # noqa: E402


def timed(
    graphs: list[Path], images: list[np.ndarray], threads: int, rounds: int
) -> list[tuple[float, list]]:
    """(median ms per frame over ``rounds`` interleaved passes, detections of the last pass) per graph."""
    segs = [InstanceSegmenter(g, intra_op_threads=threads) for g in graphs]
    for s in segs:
        s(images[0])  # warm-up
    ms: list[list[float]] = [[] for _ in segs]
    dets: list[list] = [[] for _ in segs]
    for _ in range(rounds):
        for k, s in enumerate(segs):
            start = time.perf_counter()
            dets[k] = [s(im) for im in images]
            ms[k].append((time.perf_counter() - start) * 1e3 / len(images))
    return [(float(np.median(m)), d) for m, d in zip(ms, dets)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graphs", nargs="+", type=Path, help="float Mask R-CNN-lite .onnx files")
    ap.add_argument(
        "--data", default=str(ROOT / "data" / "bench" / "indoor_160"), help="COCO folder (test split)"
    )
    ap.add_argument("--out-dir", type=Path, help="where the int8 copies go (default: beside each graph)")
    ap.add_argument("--frames", default="data/nav_indoor/room000_testing", help="RGB-D sequence for timing")
    ap.add_argument("--every", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--box-px", type=float, default=2.0)
    a = ap.parse_args()
    frames, _, _ = read_rgbd_sequence(a.frames)
    images = [read_rgb(f.rgb_path) for f in frames[:: a.every]]
    print(f"machine: {machine()}; mAP on the test split of {a.data}; time on {len(images)} frames of "
          f"{a.frames}, {a.threads} thread(s), median of {a.rounds} interleaved passes")  # fmt: skip
    rows = []
    for path in a.graphs:
        q = (a.out_dir or path.parent) / f"{path.stem}_int8.onnx"
        info = quantize_dynamic_model(path, q)
        (f_ms, f_det), (q_ms, q_det) = timed([path, q], images, a.threads, a.rounds)
        hit, total = kept(f_det, q_det, a.box_px)
        for name, graph, ms, det in ((path.name, path, f_ms, f_det), (q.name, q, q_ms, q_det)):
            m = onnx_map(graph, a.data)
            rows.append([name, f"{m['segm_mAP']:.4f}", f"{m['bbox_mAP']:.4f}", f"{ms:.1f}",
                         f"{np.mean([len(d) for d in det]):.2f}",
                         f"{hit} / {total}" if graph == q else f"({info['quantized_nodes']} nodes to int8)"])  # fmt: skip
    print_table("Dynamic int8 against float", ["graph", "test segm mAP", "test bbox mAP", "ms / frame", "detections / frame",
                 f"float detections kept (<= {a.box_px:g} px)"], rows)  # fmt: skip


if __name__ == "__main__":
    main()
