"""Classical baseline: match keypoints between the query and the reference render, lift the reference
ones with the rendered depth, and solve PnP with RANSAC (OpenCV SIFT or ORB + ``solvePnPRansac``)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uavloc.errors import InputError


@dataclass
class PnPResult:
    """Estimated ``T_cw`` (None when it failed), inlier and match counts."""

    T_cw: np.ndarray | None
    inliers: int
    matches: int


def _detector(method: str, n_features: int):
    if method == "sift":
        return cv2.SIFT_create(nfeatures=n_features), cv2.NORM_L2
    if method == "orb":
        return cv2.ORB_create(nfeatures=n_features), cv2.NORM_HAMMING
    raise InputError(f"method={method!r}: choose sift or orb")


def feature_pnp(
    query_rgb: np.ndarray,
    ref_rgb: np.ndarray,
    ref_depth: np.ndarray,
    K: np.ndarray,
    T_ref_cw: np.ndarray,
    method: str = "sift",
    n_features: int = 2000,
    ratio: float = 0.8,
    ransac_px: float = 3.0,
    min_inliers: int = 12,
) -> PnPResult:
    """Query pose from 2D-3D matches against a rendered reference (RGB uint8, depth m, same K)."""
    if query_rgb.shape[:2] != ref_depth.shape or ref_rgb.shape[:2] != ref_depth.shape:
        raise InputError(
            f"query {query_rgb.shape}, reference {ref_rgb.shape} and depth {ref_depth.shape} must share H, W"
        )
    detector, norm = _detector(method, n_features)
    grey = [cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_RGB2GRAY) for im in (query_rgb, ref_rgb)]
    (kq, dq), (kr, dr) = (detector.detectAndCompute(g, None) for g in grey)
    if dq is None or dr is None or len(kq) < 2 or len(kr) < 2:
        return PnPResult(None, 0, 0)
    pairs = cv2.BFMatcher(norm).knnMatch(dq, dr, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < ratio * p[1].distance]
    if len(good) < max(min_inliers, 4):
        return PnPResult(None, 0, len(good))
    uv_q = np.float64([kq[m.queryIdx].pt for m in good])
    uv_r = np.float64([kr[m.trainIdx].pt for m in good])
    col, row = np.round(uv_r).astype(int).T
    h, w = ref_depth.shape
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    z = np.zeros(len(good))
    z[inside] = ref_depth[row[inside], col[inside]]
    ok = np.isfinite(z) & (z > 0)
    if ok.sum() < max(min_inliers, 4):
        return PnPResult(None, 0, len(good))
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    points_c = np.stack([(uv_r[ok, 0] - cx) / fx * z[ok], (uv_r[ok, 1] - cy) / fy * z[ok], z[ok]], 1)
    R, t = T_ref_cw[:3, :3], T_ref_cw[:3, 3]
    points_w = (points_c - t) @ R  # R^T (p - t)
    # PnP in a frame centred on the points: the ENU magnitudes would cost solvePnP precision.
    centre = points_w.mean(0)
    success, rvec, tvec, inliers = cv2.solvePnPRansac(
        points_w - centre, uv_q[ok], K.astype(np.float64), None, reprojectionError=ransac_px,
        iterationsCount=1000, confidence=0.999, flags=cv2.SOLVEPNP_EPNP,
    )  # fmt: skip
    if not success or inliers is None or len(inliers) < min_inliers:
        return PnPResult(None, 0 if inliers is None else len(inliers), len(good))
    idx = inliers[:, 0]
    rvec, tvec = cv2.solvePnPRefineLM(
        points_w[idx] - centre, uv_q[ok][idx], K.astype(np.float64), None, rvec, tvec
    )
    R_est = cv2.Rodrigues(rvec)[0]
    T = np.eye(4)
    T[:3, :3] = R_est
    T[:3, 3] = tvec[:, 0] - R_est @ centre
    return PnPResult(T, len(idx), len(good))
