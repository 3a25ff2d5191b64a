"""The pose-head unit census of benchmarks/landnet_dead_units.py on heads with hand-set biases."""

from __future__ import annotations

import pytest
import torch

from benchmarks.landnet_dead_units import head_unit_census
from models.posenet import PoseNet


@pytest.mark.parametrize("activation", ["relu", "gelu"])
def test_census_counts_units_below_zero_on_every_frame(activation):
    torch.manual_seed(0)
    net = PoseNet(image_size=(64, 64), backbone="resnet18", head_hidden=8, head_activation=activation)
    first = net.position_head[0]
    with torch.no_grad():  # 3 units always at -1, 5 always at +1, whatever the image
        first.weight.zero_()
        first.bias.copy_(torch.tensor([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0]))
    net.train()
    images = torch.randn(5, 3, 64, 64)
    census = head_unit_census(net, images, batch_size=2)
    assert census["position_head"] == {"units": 8, "never_active": 3, "active_share": pytest.approx(5 / 8)}
    assert net.training  # the census leaves the mode as it found it
    # The orientation head against its pre-activations computed without hooks.
    net.eval()
    with torch.no_grad():
        pre = net.orientation_head[0](net.backbone(images))
    expected = {
        "units": 8,
        "never_active": int((pre <= 0).all(0).sum()),
        "active_share": float((pre > 0).float().mean()),
    }
    assert census["orientation_head"] == pytest.approx(expected)
