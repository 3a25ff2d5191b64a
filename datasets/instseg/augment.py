"""Training augmentation of (image, targets): horizontal flip, seeded per (seed, epoch, index).

Random *resize* is done where torchvision's Mask R-CNN resizes anyway: its transform picks one of
``model.net.min_size_train`` per image in training (multi-scale training, as mmdetection's
RandomResize of the thesis's 1x recipe); a resize here would be undone by that transform.
"""

from __future__ import annotations

import numpy as np


def hflip(image: np.ndarray, targets: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Mirror an HxWx3 image, its [n,H,W] masks and x1y1x2y2 boxes about the vertical axis."""
    w = image.shape[1]
    out = dict(targets)
    boxes = targets["boxes"].copy()
    boxes[:, [0, 2]] = w - targets["boxes"][:, [2, 0]]
    out["boxes"] = boxes
    out["masks"] = np.ascontiguousarray(targets["masks"][:, :, ::-1])
    return np.ascontiguousarray(image[:, ::-1]), out


def augment(
    image: np.ndarray, targets: dict[str, np.ndarray], rng: np.random.Generator, flip_prob: float = 0.5
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Flip with probability ``flip_prob``."""
    if flip_prob > 0 and rng.random() < flip_prob:
        return hflip(image, targets)
    return image, targets
