"""COCO run-length encoding in numpy (no pycocotools in the runtime): uncompressed ``counts`` lists.

COCO RLE runs over the mask in column-major (Fortran) order and starts with a run of zeros (possibly
of length 0). ``{"size": [h, w], "counts": [...]}`` is what pycocotools' ``frPyObjects`` reads.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavloc.errors import InputError


def encode(mask: np.ndarray) -> dict[str, Any]:
    """Binary mask [H, W] -> uncompressed COCO RLE."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InputError(f"mask must be [H, W], got shape {mask.shape}")
    flat = mask.astype(bool).ravel(order="F")
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    runs = np.diff(bounds)
    if flat.size and flat[0]:
        runs = np.concatenate([[0], runs])
    return {"size": [int(mask.shape[0]), int(mask.shape[1])], "counts": runs.astype(np.int64).tolist()}


def decode(rle: dict[str, Any]) -> np.ndarray:
    """Uncompressed COCO RLE -> bool mask [H, W]."""
    h, w = (int(v) for v in rle["size"])
    counts = np.asarray(rle["counts"], dtype=np.int64)
    if not isinstance(rle["counts"], list) or counts.sum() != h * w:
        raise InputError(f"RLE counts must be a list summing to {h}x{w}={h * w}")
    values = np.arange(len(counts)) % 2 == 1
    return np.repeat(values, counts).reshape((h, w), order="F")
