"""GatherMergeRoIAlign: the traced/ONNX level merge equals torchvision's pooler, without its scatter."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import onnx
import onnxruntime as ort
import torch
from torch import nn
from torchvision.ops import MultiScaleRoIAlign

from models.roi_pool import GatherMergeRoIAlign

NAMES = ["0", "1", "2", "3"]
IMAGE = (512, 640)


def _features(generator: torch.Generator) -> OrderedDict:
    h, w = IMAGE
    return OrderedDict((n, torch.rand(1, 8, h // 2 ** (i + 2), w // 2 ** (i + 2), generator=generator))
                       for i, n in enumerate(NAMES))  # fmt: skip


def _boxes(generator: torch.Generator, n: int = 60) -> torch.Tensor:
    # sides from 4 px to the image's height: levels 0-2 by chance, and two 500 px boxes on level 3
    size = torch.exp(torch.rand(n, 2, generator=generator) * np.log(IMAGE[0] / 4.0)) * 4.0
    size[:2] = 500.0
    x1 = torch.rand(n, generator=generator) * (IMAGE[1] - size[:, 0])
    y1 = torch.rand(n, generator=generator) * (IMAGE[0] - size[:, 1]).clamp(min=0)
    return torch.stack([x1, y1, x1 + size[:, 0], y1 + size[:, 1]], 1)


class _Pool(nn.Module):
    def __init__(self, pool: nn.Module):
        super().__init__()
        self.pool = pool

    def forward(self, f0, f1, f2, f3, boxes):
        return self.pool(OrderedDict(zip(NAMES, (f0, f1, f2, f3))), [boxes], [IMAGE])


def test_traced_merge_equals_torchvision_and_has_no_scatter(tmp_path):
    g = torch.Generator().manual_seed(0)
    feats, boxes = _features(g), _boxes(g)
    want = MultiScaleRoIAlign(NAMES, 7, 2)(feats, [boxes], [IMAGE])
    ours = _Pool(GatherMergeRoIAlign(NAMES, 7, 2))
    assert len(torch.unique(_levels(feats, boxes))) == 4  # the boxes exercise every level
    torch.testing.assert_close(ours(*feats.values(), boxes), want)  # eager: torchvision's own path
    path = tmp_path / "pool.onnx"
    torch.onnx.export(ours, (*feats.values(), boxes), str(path), opset_version=18, dynamo=False,
                      input_names=["f0", "f1", "f2", "f3", "boxes"], dynamic_axes={"boxes": {0: "n"}})  # fmt: skip
    ops = {node.op_type for node in onnx.load(str(path)).graph.node}
    assert "Gather" in ops and "ScatterElements" not in ops and "ScatterND" not in ops
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for n in (60, 23, 2):  # another RoI count than at trace time
        b = _boxes(g, n)
        got = session.run(
            None, {**{f"f{i}": f.numpy() for i, f in enumerate(feats.values())}, "boxes": b.numpy()}
        )[0]
        ref = MultiScaleRoIAlign(NAMES, 7, 2)(feats, [b], [IMAGE]).numpy()
        np.testing.assert_allclose(got, ref, atol=1e-5)


def _levels(feats, boxes) -> torch.Tensor:
    pool = MultiScaleRoIAlign(NAMES, 7, 2)
    pool(feats, [boxes], [IMAGE])
    return pool.map_levels([boxes])
