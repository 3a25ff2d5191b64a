"""View-frustum planes of an OpenCV pinhole camera and conservative AABB culling, in numpy."""

from __future__ import annotations

import numpy as np

from ..geometry import PinholeCamera

__all__ = ["frustum_planes", "boxes_in_frustum", "box_distance"]


def frustum_planes(camera: PinholeCamera, T_cw: np.ndarray, near: float, far: float) -> np.ndarray:
    """World-frame planes ``[6, 4]`` ``(n, d)`` with ``n . x + d >= 0`` inside the view frustum.

    The side planes pass through the outer pixel edges (``u = -0.5`` and ``u = W - 0.5``, same in v).
    """
    T_cw = np.asarray(T_cw, dtype=np.float64)
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    left = (-0.5 - camera.cx) / camera.fx
    right = (camera.width - 0.5 - camera.cx) / camera.fx
    top = (-0.5 - camera.cy) / camera.fy
    bottom = (camera.height - 0.5 - camera.cy) / camera.fy
    planes_c = np.array(
        [
            [1.0, 0.0, -left, 0.0],  # x/z >= left
            [-1.0, 0.0, right, 0.0],  # x/z <= right
            [0.0, 1.0, -top, 0.0],
            [0.0, -1.0, bottom, 0.0],
            [0.0, 0.0, 1.0, -near],  # z >= near
            [0.0, 0.0, -1.0, far],  # z <= far
        ]
    )
    n_c = planes_c[:, :3]
    n_w = n_c @ R  # (R^T n)^T
    d_w = planes_c[:, 3] + n_c @ t
    return np.concatenate([n_w, d_w[:, None]], axis=1)


def boxes_in_frustum(lo: np.ndarray, hi: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """AABBs ``lo, hi [B, 3]`` vs ``planes [P, 4]`` -> bool ``[B]``: False only for boxes surely outside.

    Conservative test: a box is culled when its corner farthest along a plane's normal is outside it.
    """
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    n, d = planes[:, :3], planes[:, 3]
    p = np.where(n[None] >= 0, hi[:, None, :], lo[:, None, :])  # [B, P, 3]
    return np.all(np.einsum("bpk,pk->bp", p, n) + d >= 0, axis=1)


def box_distance(lo: np.ndarray, hi: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Euclidean distance from ``point [3]`` to each AABB ``lo, hi [B, 3]`` (0 inside)."""
    gap = np.maximum(np.maximum(np.atleast_2d(lo) - point, point - np.atleast_2d(hi)), 0.0)
    return np.linalg.norm(gap, axis=1)
