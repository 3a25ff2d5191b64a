"""Render a distorted OpenCV camera: rasterise an ideal pinhole image, then remap it with OpenCV.

The rasteriser is pure pinhole (straight edges stay straight). For a camera with distortion we
render an ideal camera with the same fx, fy on a canvas large enough to hold every ray the distorted
image sees, then for each distorted pixel look up its ideal position
``K_ideal @ undistort(pixel)`` (``PinholeCamera.pixel_to_normalized``). RGB is sampled bilinearly;
depth and ids by nearest neighbour (bilinear depth would invent surfaces across occlusion edges).
Camera-space z is the same for both images (same ray, same point). Maps are cached per camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from ..geometry import PinholeCamera

__all__ = ["DistortionRemap"]

_MAX_CANVAS_SCALE = 3.0


@dataclass(eq=False)
class DistortionRemap:
    """Ideal camera to render and the ``cv2.remap`` maps from it to the distorted ``camera``."""

    camera: PinholeCamera
    ideal: PinholeCamera
    map_x: np.ndarray
    map_y: np.ndarray

    @classmethod
    def for_camera(cls, camera: PinholeCamera) -> DistortionRemap:
        """Build the ideal camera and maps for ``camera`` (vectorised Newton undistortion of every pixel)."""
        W, H = camera.width, camera.height
        u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        xn = camera.pixel_to_normalized(np.stack([u, v], axis=-1))
        ux = camera.fx * xn[..., 0]
        uy = camera.fy * xn[..., 1]
        ok = np.isfinite(ux) & np.isfinite(uy)
        if not np.any(ok):
            raise InputError(
                f"camera distortion {camera.dist} has no inverse anywhere in the image; check it"
            )
        # Ideal canvas: covers all finite ideal positions (+1 px margin), capped in size.
        lo_x, hi_x = float(ux[ok].min()) - 1, float(ux[ok].max()) + 1
        lo_y, hi_y = float(uy[ok].min()) - 1, float(uy[ok].max()) + 1
        cap_w, cap_h = _MAX_CANVAS_SCALE * W, _MAX_CANVAS_SCALE * H
        if hi_x - lo_x > cap_w or hi_y - lo_y > cap_h:
            raise InputError(
                f"camera distortion {camera.dist} needs an ideal canvas over {_MAX_CANVAS_SCALE:g}x the image; "
                "render without distortion (distortion='ignore') or check the coefficients"
            )
        cx, cy = -math.floor(lo_x), -math.floor(lo_y)
        Wi, Hi = int(math.ceil(hi_x)) + cx + 1, int(math.ceil(hi_y)) + cy + 1
        ideal = PinholeCamera(Wi, Hi, camera.fx, camera.fy, float(cx), float(cy))
        map_x = np.where(ok, ux + cx, -10.0).astype(np.float32)
        map_y = np.where(ok, uy + cy, -10.0).astype(np.float32)
        return cls(camera, ideal, map_x, map_y)

    def apply(self, rgb: np.ndarray, depth: np.ndarray, ids: np.ndarray | None):
        """Ideal-camera images -> distorted-camera images (same dtypes; outside = 0 depth, -1 id)."""
        border = cv2.BORDER_CONSTANT
        out_rgb = cv2.remap(rgb, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=border)
        out_depth = cv2.remap(
            depth, self.map_x, self.map_y, cv2.INTER_NEAREST, borderMode=border, borderValue=0
        )
        out_ids = None
        if ids is not None:
            f = cv2.remap(
                ids.astype(np.float32),
                self.map_x,
                self.map_y,
                cv2.INTER_NEAREST,
                borderMode=border,
                borderValue=-1,
            )
            out_ids = f.astype(np.int32)
        return out_rgb, out_depth, out_ids
