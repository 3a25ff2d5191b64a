"""PnP from matched segments (papers/002 Sec. 3.10): 3D world centroids of the global map against the
2D mask centres of the current frame, OpenCV RANSAC (AP3P minimal sets, so 4 matches suffice)
followed by Levenberg-Marquardt on the inliers, with the pose covariance from the reprojection
Jacobian. Centroids of partially seen objects are not the 3D point the mask centre images; that
centroid shift is the thesis's x-axis bias and is why the pixel noise here is large (config).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uavloc.geometry import adjoint, invert, se3_exp, skew

__all__ = ["PnPConfig", "SegmentPnP", "solve_segment_pnp", "body_pose_covariance"]


@dataclass(frozen=True)
class PnPConfig:
    min_matches: int = 4
    ransac_px: float = 15.0
    iterations: int = 200
    confidence: float = 0.99
    min_inliers: int = 4
    sigma_px: float = 6.0
    max_reprojection_px: float = 25.0


@dataclass
class SegmentPnP:
    """``T_cw`` (None on failure), inlier mask, RMS reprojection (px) and the 6x6 covariance of the
    left perturbation ``T_cw <- Exp(delta) T_cw`` (delta = [w, v] in the camera frame)."""

    T_cw: np.ndarray | None
    inliers: np.ndarray
    rms_px: float
    cov_delta: np.ndarray | None
    reason: str = ""


def _project_jac(X_c: np.ndarray, K: np.ndarray) -> np.ndarray:
    """d(uv)/d(delta) [M,2,6] of pinhole projection for left-perturbed camera points ``X_c``."""
    x, y, z = X_c.T
    fx, fy = K[0, 0], K[1, 1]
    Jp = np.zeros((len(X_c), 2, 3))
    Jp[:, 0, 0], Jp[:, 0, 2] = fx / z, -fx * x / z**2
    Jp[:, 1, 1], Jp[:, 1, 2] = fy / z, -fy * y / z**2
    Jx = np.concatenate([-skew(X_c), np.broadcast_to(np.eye(3), (len(X_c), 3, 3))], axis=2)
    return Jp @ Jx


def solve_segment_pnp(points_w: np.ndarray, uv: np.ndarray, K: np.ndarray, cfg: PnPConfig = PnPConfig(),
                      dist: np.ndarray | None = None, sigma_px: float | None = None) -> SegmentPnP:  # fmt: skip
    """Camera pose from ``points_w`` [M,3] world <-> ``uv`` [M,2] pixels (M >= ``cfg.min_matches``).

    The covariance uses ``max(sigma_px or cfg.sigma_px, rms)`` pixels of noise per point; pass the
    image-space equivalent of the 3D points' error as ``sigma_px`` when that dominates.
    """
    points_w = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    m = len(points_w)
    none = np.zeros(m, dtype=bool)
    if m < max(cfg.min_matches, 4):
        return SegmentPnP(None, none, float("nan"), None, f"{m} matches < {max(cfg.min_matches, 4)}")
    centre = points_w.mean(0)  # solve in a frame centred on the points (conditioning)
    Pc = points_w - centre
    dist = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        Pc, uv, K, dist, iterationsCount=cfg.iterations, reprojectionError=cfg.ransac_px,
        confidence=cfg.confidence, flags=cv2.SOLVEPNP_AP3P,
    )  # fmt: skip
    if not ok or inl is None or len(inl) < cfg.min_inliers:
        return SegmentPnP(None, none, float("nan"), None, "ransac failed")
    idx = inl[:, 0]
    if len(idx) >= 4:
        rvec, tvec = cv2.solvePnPRefineLM(Pc[idx], uv[idx], K, dist, rvec, tvec)
    R = cv2.Rodrigues(rvec)[0]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, tvec[:, 0] - R @ centre
    X_c = points_w @ R.T + T[:3, 3]
    if np.any(X_c[idx, 2] <= 0):
        return SegmentPnP(None, none, float("nan"), None, "points behind the camera")
    proj = cv2.projectPoints(points_w, cv2.Rodrigues(R)[0], T[:3, 3], K, dist)[0][:, 0]
    err = np.linalg.norm(proj - uv, axis=1)
    inliers = np.zeros(m, dtype=bool)
    inliers[idx] = True
    rms = float(np.sqrt(np.mean(err[idx] ** 2)))
    if rms > cfg.max_reprojection_px:
        return SegmentPnP(None, inliers, rms, None, f"rms {rms:.1f} px > {cfg.max_reprojection_px}")
    J = _project_jac(X_c[idx], K).reshape(-1, 6)
    JtJ = J.T @ J
    if np.linalg.cond(JtJ) > 1e12:
        return SegmentPnP(None, inliers, rms, None, "degenerate geometry")
    sigma = max(cfg.sigma_px if sigma_px is None else sigma_px, rms)
    return SegmentPnP(T, inliers, rms, sigma**2 * np.linalg.inv(JtJ))


def body_pose_covariance(
    cov_delta: np.ndarray, T_cw: np.ndarray, T_bc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body pose ``(p_wb, R_wb)`` and its covariance in the EKF's ``[dp (world), dtheta (body)]``.

    ``T_cw <- Exp(delta) T_cw`` gives ``T_wb <- T_wb Exp(-Ad(T_bc) delta)``; a right twist
    ``[w, v]`` of ``T_wb`` moves the position by ``R_wb v`` and the attitude by ``w``.
    """
    T_wb = invert(T_cw) @ invert(T_bc)
    A = -adjoint(T_bc)
    M = np.zeros((6, 6))
    M[0:3, 3:6] = T_wb[:3, :3]
    M[3:6, 0:3] = np.eye(3)
    J = M @ A
    cov = J @ cov_delta @ J.T
    return T_wb[:3, 3].copy(), T_wb[:3, :3].copy(), 0.5 * (cov + cov.T)


def perturb(T_cw: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``Exp(delta) T_cw`` (for tests)."""
    return se3_exp(delta) @ T_cw
