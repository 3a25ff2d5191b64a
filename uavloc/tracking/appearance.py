"""A light appearance encoder for BoT-SORT's optional appearance cost (no ReID network needed).

``HistogramEncoder`` describes each box by a normalised hue-saturation histogram of its crop (padded
so a few-pixel target still yields pixels). Any callable ``(image, boxes) -> (N, D)`` can replace it,
e.g. an ONNX ReID model.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["HistogramEncoder"]


class HistogramEncoder:
    """HSV hue x saturation histogram (``bins`` x ``bins``) of every box crop, L2-normalised."""

    def __init__(self, bins: int = 8, pad_px: int = 2):
        self.bins, self.pad = int(bins), int(pad_px)

    def __call__(self, image: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.ndim == 2:
            image = np.repeat(image[..., None], 3, axis=2)
        hsv = cv2.cvtColor(image.astype(np.uint8), cv2.COLOR_RGB2HSV)
        h, w = hsv.shape[:2]
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        x1 = np.clip(np.floor(b[:, 0]) - self.pad, 0, w - 1).astype(int)
        y1 = np.clip(np.floor(b[:, 1]) - self.pad, 0, h - 1).astype(int)
        x2 = np.clip(np.ceil(b[:, 2]) + self.pad, x1 + 1, w).astype(int)
        y2 = np.clip(np.ceil(b[:, 3]) + self.pad, y1 + 1, h).astype(int)
        out = np.zeros((len(b), self.bins * self.bins))
        for i in range(len(b)):  # one histogram per box (a handful per frame), not per pixel
            crop = hsv[y1[i] : y2[i], x1[i] : x2[i]]
            hist = cv2.calcHist([crop], [0, 1], None, [self.bins, self.bins], [0, 180, 0, 256]).ravel()
            out[i] = hist / max(float(np.linalg.norm(hist)), 1e-12)
        return out
