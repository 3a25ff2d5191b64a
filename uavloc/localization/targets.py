"""Target geo-localisation: a query pixel lifted onto the rendered surface at the estimated pose, to WGS84.

The surface is the depth rendered at the reference pose (which the localiser already has), so no
second render is needed: a point on the query ray at distance ``s`` is projected into the reference
view and ``s`` is moved until its reference depth equals the rendered depth there (a fixed point
that converges in a few steps when the two views are close, as they are after tracking). A test
holds it to the depth rendered at the estimated pose itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.localization.jngo import sample_maps


@dataclass
class LiftedTargets:
    """ENU points [T,3] (NaN where not lifted), WGS84 (lat_deg, lon_deg, h) [T,3], a reason per target."""

    enu: np.ndarray
    wgs84: np.ndarray
    valid: np.ndarray
    reasons: list[str]


def _nearest_valid_depth(depth: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear depth at ``uv`` where all four taps have depth, else NaN (edges of sky/off-map)."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
    values, inside = sample_maps(d[..., None], uv.astype(np.float32))
    out = values[:, 0].astype(np.float64)
    out[~inside] = np.nan
    return out


def lift_pixels(
    uv: np.ndarray,
    camera: PinholeCamera,
    T_cw: np.ndarray,
    ref_depth: np.ndarray,
    T_ref: np.ndarray,
    iterations: int = 8,
    tolerance: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """World points [T,3] of query pixels ``uv`` [T,2] seen at ``T_cw``, on the surface of ``ref_depth``.

    Returns (points, status) with status 0 = ok, 1 = outside the image, 2 = no depth (sky or off
    the map), 3 = did not converge (occlusion edge).
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    status = np.zeros(len(uv), dtype=np.int64)
    outside = ~((uv[:, 0] >= -0.5) & (uv[:, 0] <= camera.width - 0.5))
    outside |= ~((uv[:, 1] >= -0.5) & (uv[:, 1] <= camera.height - 0.5))
    status[outside] = 1
    K_inv = np.linalg.inv(camera.K)
    ray_c = np.c_[uv, np.ones(len(uv))] @ K_inv.T  # query camera ray with z = 1
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    centre = -R.T @ t
    ray_w = ray_c @ R  # R^T ray
    R_ref, t_ref = T_ref[:3, :3], T_ref[:3, 3]
    s = _nearest_valid_depth(ref_depth, uv)  # first guess: the reference depth at the same pixel
    for _ in range(iterations):
        X = centre + s[:, None] * ray_w
        p = X @ R_ref.T + t_ref
        z = p[:, 2]
        uv_ref = (p[:, :2] / np.maximum(z, 1e-6)[:, None]) * [camera.fx, camera.fy] + [camera.cx, camera.cy]
        surface = _nearest_valid_depth(ref_depth, uv_ref)
        s = s * surface / np.maximum(z, 1e-6)  # z is ~ proportional to s for nearby views
    X = centre + s[:, None] * ray_w
    p = X @ R_ref.T + t_ref
    uv_ref = (p[:, :2] / np.maximum(p[:, 2], 1e-6)[:, None]) * [camera.fx, camera.fy] + [camera.cx, camera.cy]
    residual = np.abs(_nearest_valid_depth(ref_depth, uv_ref) - p[:, 2]) / np.maximum(p[:, 2], 1e-6)
    no_depth = ~np.isfinite(s) & (status == 0)
    status[no_depth] = 2
    status[(status == 0) & ~(residual <= tolerance)] = 3
    X[status != 0] = np.nan
    return X, status


STATUS_REASONS = {0: "", 1: "pixel outside the image", 2: "no depth at the pixel (sky or off the map)",
                  3: "depth did not converge (occlusion edge)"}  # fmt: skip


def geolocate(
    uv: np.ndarray,
    camera: PinholeCamera,
    T_cw: np.ndarray,
    ref_depth: np.ndarray,
    T_ref: np.ndarray,
    frame: LocalFrame,
) -> LiftedTargets:
    """Lift target pixels and convert them to WGS84 through the map's local ENU frame."""
    enu, status = lift_pixels(uv, camera, T_cw, ref_depth, T_ref)
    wgs = np.full_like(enu, np.nan)
    ok = status == 0
    if ok.any():
        lat, lon, h = frame.from_enu_deg(enu[ok])
        wgs[ok] = np.stack([lat, lon, h], -1)
    return LiftedTargets(enu, wgs, ok, [STATUS_REASONS[int(s)] for s in status])
