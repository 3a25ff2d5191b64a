"""Paste Mask R-CNN's RoI-resolution mask probabilities into the image, only for the kept detections.

torchvision pastes every detection's mask into a full-size image inside the exported graph (an
ONNX ``Loop`` writing ``N x H x W`` floats): at 640x480 that was 40% of a MobileOne Mask R-CNN's
onnxruntime time, most of it for low-score detections the runtime throws away. The graph
exported with ``export_masks: roi`` returns the ``[N, 1, M, M]`` probabilities instead and this
module pastes the detections that pass the score threshold, each into its box only. The
geometry is torchvision's ``paste_masks_in_image`` (one pixel of zero padding around the mask,
the box scaled by (M + 2) / M about its centre and truncated to integers, bilinear resize with
half-pixel centres, the probability thresholded after the resize); the tests check it against
torchvision.
"""

from __future__ import annotations

import cv2
import numpy as np


def paste_roi_masks(
    roi_masks: np.ndarray, boxes: np.ndarray, height: int, width: int, threshold: float = 0.5
) -> np.ndarray:
    """``roi_masks [n, M, M]`` (or ``[n, 1, M, M]``) probabilities + ``boxes [n, 4]`` x1 y1 x2 y2 px -> bool ``[n, H, W]``."""
    probs = np.asarray(roi_masks, dtype=np.float32)
    if probs.ndim == 4:
        probs = probs[:, 0]
    boxes = np.asarray(boxes, dtype=np.float32).reshape(-1, 4)
    n = len(boxes)
    if probs.shape[0] != n or probs.ndim != 3 or probs.shape[1] != probs.shape[2]:
        raise ValueError(f"roi_masks {probs.shape} do not match {n} boxes: expected [{n}, M, M]")
    out = np.zeros((n, int(height), int(width)), dtype=bool)
    if n == 0:
        return out
    m = probs.shape[-1]
    padded = np.pad(probs, ((0, 0), (1, 1), (1, 1)))
    # torchvision's expand_boxes + .to(int64): scaled about the centre, truncated toward zero.
    scale = np.float32((m + 2) / m)
    half = (boxes[:, 2:] - boxes[:, :2]) * np.float32(0.5) * scale
    centre = (boxes[:, 2:] + boxes[:, :2]) * np.float32(0.5)
    expanded = np.concatenate([centre - half, centre + half], axis=1).astype(np.int64)
    for i, (x0, y0, x1, y1) in enumerate(expanded):
        w = max(int(x1 - x0 + 1), 1)
        h = max(int(y1 - y0 + 1), 1)
        ix0, iy0 = max(x0, 0), max(y0, 0)
        ix1, iy1 = min(x1 + 1, width), min(y1 + 1, height)
        if ix1 <= ix0 or iy1 <= iy0:
            continue  # the box lies outside the image
        # One resize per kept detection (tens per frame, each into its own box), not per pixel.
        resized = cv2.resize(padded[i], (w, h), interpolation=cv2.INTER_LINEAR)
        out[i, iy0:iy1, ix0:ix1] = resized[iy0 - y0 : iy1 - y0, ix0 - x0 : ix1 - x0] > threshold
    return out
