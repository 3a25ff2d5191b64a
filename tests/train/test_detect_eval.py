"""The detector task's evaluation rows: single-label (each anchor's best class) and multi-label protocols."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from models.yolo import YoloDetector
from train.tasks.detect import DetectTask
from uavloc.detect import decode


def _task(multi_label: bool) -> DetectTask:
    torch.manual_seed(0)
    net = YoloDetector(n_classes=3, image_size=64, width_multiple=0.125, p2=False)
    optimizer = functools.partial(torch.optim.AdamW, lr=1e-3)
    return DetectTask(net, optimizer, ema=False, eval_conf_threshold=0.3, eval_multi_label=multi_label)


def _batch() -> dict[str, torch.Tensor]:
    images = (torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(1)) * 255).to(torch.uint8)
    return {
        "images": images,
        "targets": torch.tensor([[0, 0, 10, 10, 20, 20], [1, 2, 30, 30, 40, 44]], dtype=torch.float32),
        "gt": torch.tensor([[0, 0, 10, 10, 20, 20], [1, 2, 30, 30, 40, 44]], dtype=torch.float32),
        "pad": torch.zeros(2, 2),
        "scale": torch.ones(2),
        "orig_hw": torch.tensor([[64, 64], [64, 64]]),
        "image_id": torch.tensor([1, 2]),
    }


@pytest.mark.filterwarnings(r"ignore:You are trying to `self.log\(\)`")
def test_multi_label_eval_rows_match_the_runtime_decode():
    batch = _batch()
    rows = {}
    for multi in (False, True):
        task = _task(multi)
        # Untrained: random class biases so that some anchors clear the threshold in several classes.
        torch.manual_seed(2)
        for cls in task.net.head.cls:
            cls[-1].bias.data.uniform_(-2, 1)
        task._eval_step(batch, "val")
        rows[multi] = task._eval[0]["pred"]
        with torch.no_grad():
            boxes, scores = task.net.predict(task.net(batch["images"].float() / 255))
        want = [
            decode(boxes[i].numpy(), scores[i].numpy(), 0.3, 0.7, 300, multi_label=multi) for i in range(2)
        ]
        got = [rows[multi][rows[multi][:, 0] == i + 1] for i in range(2)]
        for (b, s, c), g in zip(want, got):
            assert len(g) == len(s)
            g, mine = g[np.argsort(-g[:, 6])], np.argsort(-s)
            assert np.allclose(g[:, 6], s[mine], atol=1e-5) and np.array_equal(g[:, 1], c[mine])
            assert np.allclose(g[:, 2:6], np.clip(b[mine], 0, 64), atol=1e-3)
    assert len(rows[True]) > len(rows[False]) > 0
