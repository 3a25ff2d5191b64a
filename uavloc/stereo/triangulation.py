"""Triangulation of image points from calibrated cameras (papers/001 sections 2.6, 3.6).

* :func:`midpoint_two`: the paper's two-ray formulas. With unit rays ``v_j = R_j^T K^-1 (u, v, 1)``
  from centres ``C_j = -R_j^T t_j``: ``d_1 = ((C_2 - C_1) x v_2) . (v_1 x v_2) / |v_1 x v_2|^2``,
  ``d_2 = ((C_1 - C_2) x v_1) . (v_2 x v_1) / |v_2 x v_1|^2``, ``p_j = C_j + d_j v_j``; the estimate is
  ``(p_1 + p_2) / 2`` and ``|p_1 - p_2|`` the gap the distance gate tests.
* :func:`midpoint_n`: the n-camera extension, the point minimising the summed squared distances to
  all rays (equal to the two-ray midpoint for n = 2).
* :func:`triangulate_dlt` (``cv2.triangulatePoints``) and :func:`triangulate_dlt_n` (SVD of the stacked
  DLT rows) for comparison; :func:`reprojection_errors` (2D) and :func:`error_3d`.
* :func:`associate_and_triangulate`: several detections per camera; pairs whose rays pass within
  ``gate_m`` are matched one-to-one by linear assignment on the gap.

Every function is batched over points (no per-point Python loop).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from uavloc.errors import InputError
from uavloc.stereo.rig import CalibratedCamera, undistort_pixels

__all__ = [
    "Rays", "pixel_rays", "midpoint_two", "midpoint_n", "triangulate_dlt", "triangulate_dlt_n",
    "reprojection_errors", "error_3d", "associate_and_triangulate",
]  # fmt: skip


@dataclass(frozen=True)
class Rays:
    """World-frame rays: ``origin (N, 3)`` (camera centre) and unit ``direction (N, 3)``."""

    origin: np.ndarray
    direction: np.ndarray


def pixel_rays(cam: CalibratedCamera, uv: np.ndarray, undistort: bool = True) -> Rays:
    """Lines of sight of pixels ``(N, 2)`` (distortion removed with ``cv2.undistortPoints`` first)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if undistort:
        uv = undistort_pixels(uv, cam.camera)
    c = cam.camera
    xy1 = np.column_stack([(uv[:, 0] - c.cx) / c.fx, (uv[:, 1] - c.cy) / c.fy, np.ones(len(uv))])
    d = xy1 @ cam.R  # rows of R^T xy1
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Rays(np.broadcast_to(cam.centre, d.shape).copy(), d)


def midpoint_two(r1: Rays, r2: Rays) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints ``(N, 3)`` and gaps ``(N,)`` of ray pairs (paper equations; NaN for parallel rays)."""
    C1, v1, C2, v2 = r1.origin, r1.direction, r2.origin, r2.direction
    n12 = np.cross(v1, v2)
    den = np.sum(n12 * n12, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        d1 = np.sum(np.cross(C2 - C1, v2) * n12, axis=1) / den
        d2 = np.sum(np.cross(C1 - C2, v1) * np.cross(v2, v1), axis=1) / den
    p1 = C1 + d1[:, None] * v1
    p2 = C2 + d2[:, None] * v2
    bad = den < 1e-18
    mid, gap = (p1 + p2) / 2, np.linalg.norm(p1 - p2, axis=1)
    mid[bad], gap[bad] = np.nan, np.nan
    return mid, gap


def midpoint_n(rays: Sequence[Rays], weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares point of ``n`` rays per target: ``sum_j (I - v_j v_j^T) (X - C_j) = 0``.

    ``rays[j]`` holds camera j's ray of every target (same N); returns points ``(N, 3)`` and each
    target's largest point-to-ray distance ``(N,)`` (the n-view gate quantity).
    """
    if len(rays) < 2:
        raise InputError(f"triangulation needs rays from at least 2 cameras, got {len(rays)}")
    V = np.stack([r.direction for r in rays], 1)  # (N, n, 3)
    C = np.stack([r.origin for r in rays], 1)
    w = (
        np.ones(V.shape[:2])
        if weights is None
        else np.asarray(weights, dtype=np.float64).reshape(V.shape[:2])
    )
    P = np.eye(3)[None, None] - V[..., :, None] * V[..., None, :]  # (N, n, 3, 3) projectors
    A = np.einsum("nj,njab->nab", w, P)
    b = np.einsum("nj,njab,njb->na", w, P, C)
    X = np.linalg.solve(A, b[..., None])[..., 0]
    diff = X[:, None, :] - C
    perp = diff - np.sum(diff * V, axis=2, keepdims=True) * V
    return X, np.linalg.norm(perp, axis=2).max(axis=1)


def triangulate_dlt(
    c1: CalibratedCamera, c2: CalibratedCamera, uv1: np.ndarray, uv2: np.ndarray
) -> np.ndarray:
    """Two-view DLT by ``cv2.triangulatePoints`` on undistorted pixels; points ``(N, 3)``."""
    a = undistort_pixels(uv1, c1.camera).T
    b = undistort_pixels(uv2, c2.camera).T
    X = cv2.triangulatePoints(c1.P, c2.P, a, b)
    return (X[:3] / X[3]).T


def triangulate_dlt_n(cams: Sequence[CalibratedCamera], uvs: Sequence[np.ndarray]) -> np.ndarray:
    """n-view homogeneous DLT: smallest right singular vector of the stacked ``(2n, 4)`` systems."""
    rows = []
    for cam, uv in zip(cams, uvs):
        u = undistort_pixels(uv, cam.camera)
        P = cam.P
        rows.append(u[:, 0:1] * P[2] - P[0])
        rows.append(u[:, 1:2] * P[2] - P[1])
    A = np.stack(rows, 1)  # (N, 2n, 4)
    _, _, Vt = np.linalg.svd(A)
    X = Vt[:, -1]
    return X[:, :3] / X[:, 3:4]


def reprojection_errors(
    cams: Sequence[CalibratedCamera], uvs: Sequence[np.ndarray], X: np.ndarray
) -> np.ndarray:
    """2D error ``(N, n_cams)``: pixel distance between each observation and the projection of ``X``."""
    out = []
    for cam, uv in zip(cams, uvs):
        proj, _ = cam.project(X)
        out.append(np.linalg.norm(proj - np.asarray(uv, dtype=np.float64).reshape(-1, 2), axis=1))
    return np.stack(out, 1)


def error_3d(X: np.ndarray, X_true: np.ndarray) -> dict[str, np.ndarray]:
    """Per-axis absolute errors and the Euclidean error of estimated vs true points."""
    d = np.asarray(X, dtype=np.float64) - np.asarray(X_true, dtype=np.float64)
    return {
        "x": np.abs(d[:, 0]),
        "y": np.abs(d[:, 1]),
        "z": np.abs(d[:, 2]),
        "norm": np.linalg.norm(d, axis=1),
    }


def associate_and_triangulate(
    cams: Sequence[CalibratedCamera], uvs: Sequence[np.ndarray], gate_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets from several detections per camera (the paper's distance gate, generalised).

    Cameras 0 and 1 give every candidate pair's midpoint and gap; pairs with gap < ``gate_m`` are
    matched one-to-one by minimum total gap. Each further camera adds, per target, its detection
    whose ray passes nearest the point (if within the gate); the point is then re-solved with
    :func:`midpoint_n`. Returns points ``(K, 3)``, the detection index per camera ``(K, n)`` (-1 when
    a camera did not contribute) and the final gate value ``(K,)``.
    """
    n = len(cams)
    if n < 2 or len(uvs) != n:
        raise InputError(
            f"need >= 2 cameras and one point array per camera, got {n} cameras and {len(uvs)} arrays"
        )
    rays = [pixel_rays(c, uv) for c, uv in zip(cams, uvs)]
    m0, m1 = len(rays[0].origin), len(rays[1].origin)
    if m0 == 0 or m1 == 0:
        return np.zeros((0, 3)), np.zeros((0, n), int), np.zeros(0)
    i0, i1 = np.meshgrid(np.arange(m0), np.arange(m1), indexing="ij")
    i0, i1 = i0.ravel(), i1.ravel()
    mid, gap = midpoint_two(
        Rays(rays[0].origin[i0], rays[0].direction[i0]), Rays(rays[1].origin[i1], rays[1].direction[i1])
    )
    # a point behind either camera is no target
    ahead = (np.sum((mid - rays[0].origin[i0]) * rays[0].direction[i0], 1) > 0) & (
        np.sum((mid - rays[1].origin[i1]) * rays[1].direction[i1], 1) > 0
    )
    cost = np.where(np.isfinite(gap) & ahead & (gap < gate_m), gap, np.inf).reshape(m0, m1)
    big = 1e9
    r, c = linear_sum_assignment(np.where(np.isfinite(cost), cost, big))
    keep = np.isfinite(cost[r, c])
    r, c = r[keep], c[keep]
    index = -np.ones((len(r), n), int)
    index[:, 0], index[:, 1] = r, c
    X = mid.reshape(m0, m1, 3)[r, c]
    g = cost[r, c]
    for j in range(2, n):
        if len(rays[j].origin) == 0 or len(X) == 0:
            continue
        diff = X[:, None, :] - rays[j].origin[None]
        perp = diff - np.sum(diff * rays[j].direction[None], 2, keepdims=True) * rays[j].direction[None]
        dist = np.linalg.norm(perp, axis=2)
        rr, cc = linear_sum_assignment(np.where(dist < gate_m, dist, big))
        ok = dist[rr, cc] < gate_m
        index[rr[ok], j] = cc[ok]
    if n > 2 and len(X):
        for k in range(len(X)):  # per target: a handful, each a tiny solve over its own camera set
            use = np.flatnonzero(index[k] >= 0)
            if len(use) > 2:
                rk = [
                    Rays(rays[j].origin[index[k, j]][None], rays[j].direction[index[k, j]][None]) for j in use
                ]
                Xk, gk = midpoint_n(rk)
                X[k], g[k] = Xk[0], gk[0]
    return X, index, g
