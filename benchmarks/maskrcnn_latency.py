"""ONNX CPU latency of Mask R-CNN-lite vs torchvision's ``maskrcnn_resnet50_fpn`` on a 640x480 frame.

    python benchmarks/maskrcnn_latency.py [--threads 2] [--repeats 5] [--backbones ...]

Every model is exported through the project's one export path (TorchScript exporter, batch 1,
dynamic size) with test size 480 / max 640 and runs on the real TUM RGB-D colour frame (640x480).
Untrained weights with zeroed box regressors (boxes = anchors) and the score threshold at 0 make
each graph emit its configured maximum of detections (the worst case of the mask pasting); the reference is torchvision's builder itself
with its defaults (``weights=None, weights_backbone=None``, 1000 RPN proposals, 100 detections).
Latency does not depend on what the weights learned beyond that count. Prints a table and the
ratio to the reference (issue 8 goal: <= 1/3).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402

CLASSES = ["Box", "Building", "Computer", "Table", "Chair", "People", "Other"]
REFERENCE = "torchvision_maskrcnn_resnet50_fpn"


def _full_detections(net):
    """Zero the box regressors: boxes = anchors, never degenerate, so every graph keeps its maximum."""
    import torch

    rpn = net.detector.rpn.head.bbox_pred
    box = net.detector.roi_heads.box_predictor.bbox_pred
    for layer in (rpn, box):
        torch.nn.init.zeros_(layer.weight)
        torch.nn.init.zeros_(layer.bias)
    return net.eval()


def build(name: str):
    return _full_detections(_build(name))


def _build(name: str):
    import torch

    from models.maskrcnn_lite import MaskRCNNLite

    torch.manual_seed(0)
    if name == REFERENCE:
        from torchvision.models.detection import maskrcnn_resnet50_fpn

        net = MaskRCNNLite(class_names=CLASSES, backbone="resnet50_fpn", min_size=480, max_size=640,
                           box_score_thresh=0.0, export_size=(480, 640))  # fmt: skip
        # the reference graph: torchvision's own builder and defaults, wrapped for the export path
        net.detector = maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=len(CLASSES) + 1,
                                             min_size=480, max_size=640, box_score_thresh=0.0)  # fmt: skip
        return net.eval()
    return MaskRCNNLite(
        class_names=CLASSES, backbone=name, box_score_thresh=0.0, export_size=(480, 640)
    ).eval()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--backbones", nargs="+", default=["mobilenet_v3_large_fpn", "mobileone_s0_fpn", REFERENCE]
    )
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--image", default=str(ROOT.parent / "shared" / "data" / "rgbd_frames" / "TUM_color.png"))
    a = p.parse_args()
    import onnxruntime as ort

    from export.onnx_export import export_onnx
    from uavloc.instseg.rgbd_io import read_rgb

    rgb = read_rgb(a.image)
    x = np.ascontiguousarray((rgb.astype(np.float32) / 255.0).transpose(2, 0, 1)[None])
    rows, ms = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.backbones:
            net = build(name)
            params = sum(p.numel() for p in net.parameters()) / 1e6
            path, _ = export_onnx(net, Path(tmp) / f"{name}.onnx")
            options = ort.SessionOptions()
            options.intra_op_num_threads = a.threads
            session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
            n = len(session.run(None, {"image": x})[2])  # warm-up
            times = []
            for _ in range(a.repeats):
                start = time.perf_counter()
                session.run(None, {"image": x})
                times.append(1000 * (time.perf_counter() - start))
            ms[name] = float(np.median(times))
            rows.append([name, params, path.stat().st_size / 1e6, n, ms[name], float(np.min(times))])
            print(f"{name}: {ms[name]:.0f} ms median", flush=True)
    load = os.getloadavg()[0]
    print_table(
        f"Mask R-CNN ONNX latency, one {rgb.shape[1]}x{rgb.shape[0]} frame (test size 480/640), onnxruntime CPU "
        f"{a.threads} thread(s), median of {a.repeats}; {machine()}; load average {load:.1f}",
        ["model", "params M", "ONNX MB", "detections", "ms median", "ms min"],
        rows,
    )
    if REFERENCE in ms:
        for name, value in ms.items():
            if name != REFERENCE:
                print(f"{name}: {value / ms[REFERENCE]:.2f}x the reference latency (goal <= 0.33x)")


if __name__ == "__main__":
    main()
