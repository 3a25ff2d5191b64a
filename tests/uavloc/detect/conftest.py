"""A tiny exported yolo model (untrained weights, real graph) shared by the runtime tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_yolo_onnx(tmp_path_factory) -> tuple[Path, object]:
    """(path, torch model) of a width-0.125 YOLO at 64 px exported by the project's export path."""
    import torch

    from export.onnx_export import export_onnx
    from models.yolo import YoloDetector

    torch.manual_seed(0)
    net = YoloDetector(
        n_classes=3, class_names=["drone", "bird", "airplane"], width_multiple=0.125, image_size=64
    )
    # Random class bias so that some anchors clear a threshold: the runtime then has boxes to decode.
    for cls in net.head.cls:
        cls[-1].bias.data.uniform_(-3, 1)
    path = tmp_path_factory.mktemp("yolo") / "det.onnx"
    export_onnx(net, path, dynamo=False)
    return path, net.eval()
