"""ONNX CPU latency, parameters and GFLOPs of the detector variants (and of any other ONNX detector given).

    python benchmarks/detect_latency.py --size 320 --threads 1 [--onnx other.onnx ...]

Latency does not depend on the weights, so each variant is exported fresh (through the project's
export path) and timed in onnxruntime on one 1x3xSxS input: median of ``--repeats`` runs after warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import machine, print_table  # noqa: E402

VARIANTS = {
    "yolo n P3-P5 (= YOLOv8n)": dict(scale="n", p2=False),
    "yolo n + P2": dict(scale="n", p2=True),
    "yolo s P3-P5": dict(scale="s", p2=False),
}


def onnx_latency_ms(path: str | Path, size: int, threads: int, repeats: int) -> float:
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    x = np.random.default_rng(0).random((1, 3, size, size), dtype=np.float32)
    for _ in range(5):
        session.run(None, {name: x})
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        session.run(None, {name: x})
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def decode_ms(anchors: int, classes: int, above: int, repeats: int) -> float:
    """numpy decode + class-aware NMS of one image's raw outputs with ``above`` candidates over the threshold."""
    from uavloc.detect import decode

    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 320, (anchors, 2)).astype(np.float32)
    boxes = np.concatenate([xy, xy + rng.uniform(2, 40, (anchors, 2)).astype(np.float32)], 1)
    scores = rng.uniform(0, 0.2, (anchors, classes)).astype(np.float32)
    scores[rng.choice(anchors, above, replace=False), 0] = rng.uniform(0.25, 1, above)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        decode(boxes, scores, 0.25, 0.6)
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def torch_complexity(net, size: int) -> tuple[float, float]:
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        net(torch.zeros(1, 3, size, size))
    return sum(p.numel() for p in net.parameters()) / 1e6, counter.get_total_flops() / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", type=int, default=320)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--classes", type=int, default=4)
    parser.add_argument("--onnx", nargs="*", default=[], help="other ONNX detectors to time the same way")
    args = parser.parse_args()

    from export.onnx_export import export_onnx
    from models.yolo import YoloDetector

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in VARIANTS.items():
            net = YoloDetector(n_classes=args.classes, image_size=args.size, **kw).eval()
            params, gflops = torch_complexity(net, args.size)
            path = Path(tmp) / f"{name.split()[1]}_{kw['p2']}.onnx"
            export_onnx(net, path, dynamo=False)
            rows.append([name, params, gflops, onnx_latency_ms(path, args.size, args.threads, args.repeats)])
        for path in args.onnx:
            rows.append(
                [Path(path).name, "-", "-", onnx_latency_ms(path, args.size, args.threads, args.repeats)]
            )
    nms_rows = [
        [a, n, decode_ms(a, args.classes, n, args.repeats)]
        for a, n in ((2100, 50), (8500, 300), (8500, 2000))
    ]
    print_table(
        f"numpy decode + NMS per image (conf 0.25, IoU 0.6), median of {args.repeats} ({machine()})",
        ["anchors", "candidates over threshold", "ms"],
        nms_rows,
    )
    print_table(
        f"Detector ONNX latency, {args.size}x{args.size}, batch 1, {args.threads} thread(s), median of {args.repeats} ({machine()})",
        ["model", "params (M)", "GFLOPs", "latency (ms)"],
        rows,
    )


if __name__ == "__main__":
    main()
