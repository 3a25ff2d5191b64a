"""Synthetic checkerboard images with known geometry (for calibration tests and benchmarks).

Each output pixel is traced back through the camera: its (distorted) pixel centre is undistorted with
OpenCV, the ray is intersected with the board plane ``z = 0`` of the board frame, and the square
parity there gives black or white. ``supersample`` x ``supersample`` rays per pixel anti-alias the
edges so ``cornerSubPix`` sees realistic grey-level corners. Vectorised over all rays.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from uavloc.geometry import PinholeCamera

__all__ = ["Checkerboard", "render_checkerboard", "board_pose"]


@dataclass(frozen=True)
class Checkerboard:
    """``cols`` x ``rows`` inner corners, squares of ``square_m``; board frame x along cols, y along rows."""

    cols: int = 9
    rows: int = 6
    square_m: float = 0.03

    def object_points(self) -> np.ndarray:
        """Inner-corner coordinates ``(rows*cols, 3)`` in OpenCV's ``findChessboardCorners`` order."""
        j, i = np.mgrid[0 : self.rows, 0 : self.cols]
        return np.column_stack(
            [(i.ravel() + 1) * self.square_m, (j.ravel() + 1) * self.square_m, np.zeros(i.size)]
        )

    @property
    def size_m(self) -> tuple[float, float]:
        return (self.cols + 1) * self.square_m, (self.rows + 1) * self.square_m

    @property
    def centre(self) -> np.ndarray:
        w, h = self.size_m
        return np.array([w / 2, h / 2, 0.0])


def board_pose(
    board: Checkerboard, distance_m: float, tilt_rad: tuple[float, float, float], shift_m=(0.0, 0.0)
):
    """``T_cb`` (board to camera) with the board centre at ``distance_m`` ahead, rotated by XYZ ``tilt_rad``."""
    R, _ = cv2.Rodrigues(np.asarray(tilt_rad, dtype=np.float64))
    t = np.array([shift_m[0], shift_m[1], distance_m]) - R @ board.centre
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


@functools.lru_cache(maxsize=8)
def _camera_rays(camera: PinholeCamera, s: int) -> np.ndarray:
    """Camera-frame rays ``(H*s*W*s, 3)`` of the sub-pixel samples (the costly undistortion, cached)."""
    W, H = camera.width, camera.height
    off = (np.arange(s) + 0.5) / s - 0.5
    u = (np.arange(W)[:, None] + off[None, :]).ravel()
    v = (np.arange(H)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(u, v)
    pix = np.stack([uu.ravel(), vv.ravel()], 1)
    if camera.has_distortion:
        xy = cv2.undistortPoints(pix[:, None, :], camera.K, np.asarray(camera.dist)).reshape(-1, 2)
    else:
        xy = (pix - [camera.cx, camera.cy]) / [camera.fx, camera.fy]
    rays = np.column_stack([xy, np.ones(len(xy))])
    rays.setflags(write=False)
    return rays


def render_checkerboard(
    camera: PinholeCamera,
    T_cb: np.ndarray,
    board: Checkerboard,
    supersample: int = 3,
    noise_sigma: float = 2.0,
    seed: int = 0,
    background: int = 110,
) -> np.ndarray:
    """Grey uint8 image (H, W) of ``board`` seen at ``T_cb``; one white square of margin around the corners."""
    W, H, s = camera.width, camera.height, int(supersample)
    rays_c = _camera_rays(camera, s)
    R, t = T_cb[:3, :3], T_cb[:3, 3]
    # board frame: origin o = -R^T t, directions d = R^T ray; intersect z = 0
    o = -R.T @ t
    d = rays_c @ R  # (R^T ray)^T
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -o[2] / d[:, 2]
    P = o[None, :2] + lam[:, None] * d[:, :2]
    ok = np.isfinite(lam) & (lam > 0)
    q = np.floor(P / board.square_m)
    inside = ok & (q[:, 0] >= 0) & (q[:, 0] <= board.cols) & (q[:, 1] >= 0) & (q[:, 1] <= board.rows)
    # margin of one square around the checker area is white paper
    w_m, h_m = board.size_m
    m = board.square_m
    paper = ok & (P[:, 0] >= -m) & (P[:, 0] <= w_m + m) & (P[:, 1] >= -m) & (P[:, 1] <= h_m + m)
    black = inside & ((q[:, 0] + q[:, 1]) % 2 == 0)
    val = np.full(len(P), float(background))
    val[paper] = 235.0
    val[black] = 20.0
    img = val.reshape(H, s, W, s).mean(axis=(1, 3))
    if noise_sigma > 0:
        img = img + np.random.default_rng(seed).normal(0, noise_sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
