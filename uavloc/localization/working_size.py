"""The resolution the localiser works at: the query resized so both sides are multiples of the stride."""

from __future__ import annotations

import cv2
import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import PinholeCamera


def working_camera(camera: PinholeCamera, width: int | None = None, multiple: int = 8) -> PinholeCamera:
    """``camera`` resized to ``width`` (aspect kept), both sides rounded to multiples of ``multiple``."""
    width = camera.width if width is None else int(width)
    if width < 4 * multiple:
        raise InputError(f"working width {width} px is too small; use at least {4 * multiple}")
    height = camera.height * width / camera.width
    W = max(multiple, int(round(width / multiple)) * multiple)
    H = max(multiple, int(round(height / multiple)) * multiple)
    return camera if (W, H) == (camera.width, camera.height) else camera.resized(W, H)


def to_working(image: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """``image`` resized (area filter) to ``camera``'s size, uint8 RGB."""
    if image.shape[:2] == (camera.height, camera.width):
        return np.ascontiguousarray(image)
    return cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
