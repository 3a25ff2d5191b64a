"""Letterboxing (resize keeping aspect, pad with grey) and its inverse for boxes, in numpy + OpenCV.

The training side uses the same function (``datasets.detect`` imports it), so train-time and run-time
geometry agree by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Letterbox:
    """How an image was mapped into the network input: ``x_in = x * scale + pad_x`` (same for y)."""

    scale: float
    pad_x: float
    pad_y: float
    input_hw: tuple[int, int]
    image_hw: tuple[int, int]

    def boxes_to_image(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """Network-input boxes back to image pixels, clipped to the image."""
        b = np.asarray(boxes_xyxy, dtype=np.float32).copy()
        b[:, [0, 2]] = (b[:, [0, 2]] - self.pad_x) / self.scale
        b[:, [1, 3]] = (b[:, [1, 3]] - self.pad_y) / self.scale
        h, w = self.image_hw
        b[:, [0, 2]] = b[:, [0, 2]].clip(0, w)
        b[:, [1, 3]] = b[:, [1, 3]].clip(0, h)
        return b


def letterbox(
    image: np.ndarray,
    size: int | tuple[int, int],
    stride: int = 32,
    auto: bool = False,
    pad_value: int = 114,
    scale_up: bool = True,
) -> tuple[np.ndarray, Letterbox]:
    """Fit ``image`` (HxWxC uint8) into ``size`` (int = square, or (h, w)); ``auto`` pads only to a stride multiple.

    Returns the padded image and the :class:`Letterbox` that maps boxes back.
    """
    h, w = image.shape[:2]
    th, tw = (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))
    scale = min(th / h, tw / w)
    if not scale_up:
        scale = min(scale, 1.0)
    nh, nw = max(1, int(round(h * scale))), max(1, int(round(w * scale)))
    if auto:
        th = int(np.ceil(nh / stride) * stride)
        tw = int(np.ceil(nw / stride) * stride)
    if (nh, nw) != (h, w):
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        image = cv2.resize(image, (nw, nh), interpolation=interp)
    top = (th - nh) // 2
    left = (tw - nw) // 2
    out = np.full((th, tw, image.shape[2]), pad_value, dtype=image.dtype)
    out[top : top + nh, left : left + nw] = image
    # The exact scale per axis after rounding, so boxes map back without a sub-pixel drift.
    return out, Letterbox(nw / w, float(left), float(top), (th, tw), (h, w))


def to_nchw_float(images: list[np.ndarray]) -> np.ndarray:
    """Stack HxWx3 uint8 RGB images to float32 NCHW in [0, 1] (the network's input)."""
    batch = np.stack(images).astype(np.float32)
    batch *= 1.0 / 255.0
    return np.ascontiguousarray(batch.transpose(0, 3, 1, 2))
