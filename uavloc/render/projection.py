"""OpenCV pinhole intrinsics -> OpenGL clip space, exactly, and camera-relative model-view matrices.

Pixel-centre convention (DESIGN.md): pixel (i, j) has its centre at u = i, v = j. OpenGL samples
pixel i at window x = i + 0.5, so x_window = u + 0.5, i.e. x_ndc = 2 (u + 0.5) / W - 1, with
u = fx X/Z + cx; the same for y with v, so window row j holds image row v = j and the framebuffer
read back bottom-up (glReadPixels) is the image top-down: no flip. z_ndc maps [near, far] to [-1, 1]
(it only drives the depth test; metric depth is written separately). Distortion is not part of
the projection (see ``distortion.py``).
"""

from __future__ import annotations

import numpy as np

from ..geometry import PinholeCamera

__all__ = ["gl_projection", "translation", "model_view"]


def gl_projection(camera: PinholeCamera, near: float, far: float) -> np.ndarray:
    """4x4 float64 clip-from-camera matrix for ``camera`` (OpenCV axes: x right, y down, z forward)."""
    W, H = camera.width, camera.height
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * camera.fx / W
    P[0, 2] = 2.0 * (camera.cx + 0.5) / W - 1.0
    P[1, 1] = 2.0 * camera.fy / H
    P[1, 2] = 2.0 * (camera.cy + 0.5) / H - 1.0
    P[2, 2] = (far + near) / (far - near)
    P[2, 3] = -2.0 * far * near / (far - near)
    P[3, 2] = 1.0
    return P


def translation(origin: np.ndarray) -> np.ndarray:
    """4x4 float64 translation by ``origin``."""
    T = np.eye(4)
    T[:3, 3] = origin
    return T


def model_view(T_cw: np.ndarray, origin: np.ndarray, T_wo: np.ndarray | None = None) -> np.ndarray:
    """float64 camera-from-vertex matrix: ``T_cw @ T_wo @ translate(origin)`` (vertices are origin offsets)."""
    M = T_cw if T_wo is None else T_cw @ T_wo
    out = M.copy()
    out[:3, 3] = M[:3, :3] @ origin + M[:3, 3]
    return out
