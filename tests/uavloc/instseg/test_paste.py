"""The runtime's mask paste against torchvision's ``paste_masks_in_image`` (the in-graph one)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchvision.models.detection.roi_heads import paste_masks_in_image

from uavloc.instseg.paste import paste_roi_masks


def test_paste_equals_torchvision():
    rng = np.random.default_rng(0)
    n, h, w = 120, 120, 160
    # smooth-ish probabilities: a ramp plus noise, so the 0.5 contour crosses the box
    probs = np.clip(0.3 * rng.random((n, 1, 28, 28)) + np.linspace(0, 1, 28)[None, None, :, None], 0, 1)
    centre = rng.uniform(-20, 180, (n, 2))
    size = rng.uniform(0.5, 90, (n, 2))  # sub-pixel to larger than the 28-px RoI: up- and downscaling
    boxes = np.concatenate([centre - size / 2, centre + size / 2], axis=1)
    boxes[:, 0::2] = boxes[:, 0::2].clip(0, w)  # the detector clips its boxes to the image
    boxes[:, 1::2] = boxes[:, 1::2].clip(0, h)
    probs, boxes = probs.astype(np.float32), boxes.astype(np.float32)
    want = paste_masks_in_image(torch.from_numpy(probs), torch.from_numpy(boxes), (h, w))[:, 0].numpy() > 0.5
    got = paste_roi_masks(probs, boxes, h, w)
    assert got.shape == (n, h, w) and got.dtype == bool
    assert want.any(axis=(1, 2)).sum() > n // 2  # most boxes paste something: the test has teeth
    np.testing.assert_array_equal(got, want)


def test_paste_empty_and_bad_shapes():
    assert paste_roi_masks(np.zeros((0, 1, 28, 28)), np.zeros((0, 4)), 10, 12).shape == (0, 10, 12)
    with pytest.raises(ValueError, match="do not match"):
        paste_roi_masks(np.zeros((2, 28, 28)), np.zeros((3, 4)), 10, 12)
