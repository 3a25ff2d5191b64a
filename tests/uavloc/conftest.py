"""Fixtures shared by the runtime's tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def pilot_onnx(tmp_path_factory) -> Path:
    """A small untrained PiLoT extractor exported with its uavloc metadata (family ``pilot``)."""
    import torch

    from export.onnx_export import export_onnx
    from models.mobileone_unet import MobileOneUNet

    torch.manual_seed(0)
    net = MobileOneUNet(decoder_channels=(32, 16, 16), feature_dim=8, export_size=(48, 64))
    path = tmp_path_factory.mktemp("pilot") / "pilot.onnx"
    export_onnx(net, path, dynamo=False)
    return path
