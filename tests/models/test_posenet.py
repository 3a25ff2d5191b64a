"""PoseNet baseline: torchvision ResNet without downloads, LandNet's outputs and export."""

from __future__ import annotations

import pytest
import torch

from models.posenet import PoseNet
from models.registry import create_model


def test_outputs_match_landnet_contract():
    torch.manual_seed(0)
    net = create_model("posenet", image_size=(64, 64), backbone="resnet18", head_hidden=16).eval()
    out = net(torch.randn(2, 3, 64, 64))
    assert out["position"].shape == (2, 3)
    assert torch.allclose(out["quaternion"].norm(dim=-1), torch.ones(2), atol=1e-6)
    assert net.family == "landnet" and net.export_spec().outputs[1].name == "quaternion"
    # the orientation head starts near the identity quaternion
    assert torch.allclose(net.orientation_head[-1].bias, torch.tensor([1.0, 0, 0, 0]))


def test_backbone_is_a_random_init_resnet():
    a = PoseNet(image_size=(64, 64), backbone="resnet18", head_hidden=8)
    assert isinstance(a.backbone.fc, torch.nn.Identity) and a.position_head[0].in_features == 512
    with pytest.raises(ValueError, match="resnet18"):
        PoseNet(backbone="vgg16")


@pytest.mark.parametrize("activation", ["relu", "gelu"])
def test_export_parity(tmp_path, activation):
    from export.onnx_export import export_onnx

    net = PoseNet(image_size=(64, 64), backbone="resnet18", head_hidden=8, head_activation=activation)
    _, meta = export_onnx(net, tmp_path / "p.onnx", dynamo=False)
    assert meta.parity["passed"] and meta.preprocessing["architecture"]["name"] == "posenet"
