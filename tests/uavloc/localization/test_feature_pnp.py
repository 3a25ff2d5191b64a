"""SIFT/ORB + PnP baseline recovers a known pose from a rendered pair (a textured plane), fails cleanly."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.localization.feature_pnp import feature_pnp
from uavloc.metrics.pose import pose_errors

K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])


def _pose(centre, tilt=0.0):
    R_wc = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], float)  # looking straight down, image top north
    c, s = np.cos(tilt), np.sin(tilt)
    R_wc = R_wc @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    T = np.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ np.asarray(centre, float)
    return T


def _render_plane(texture, T_cw, size=(240, 320), metres_per_px=0.5):
    """Image and z-depth of the plane z=0 textured with ``texture`` (texel (0,0) at world (0,0))."""
    h, w = size
    v, u = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    centre = -R.T @ t
    rays_w = rays @ R
    s = -centre[2] / rays_w[..., 2]
    xy = centre[:2] + s[..., None] * rays_w[..., :2]
    col = np.clip((xy[..., 0] / metres_per_px).astype(int) % texture.shape[1], 0, texture.shape[1] - 1)
    row = np.clip((-xy[..., 1] / metres_per_px).astype(int) % texture.shape[0], 0, texture.shape[0] - 1)
    return texture[row, col], s.astype(np.float32)  # ray z = 1 in camera frame, so s is the z-depth


@pytest.fixture(scope="module")
def texture():
    rng = np.random.default_rng(0)
    import cv2

    noise = rng.random((600, 600)).astype(np.float32)
    tex = cv2.GaussianBlur(noise, (0, 0), 2.0)
    tex = ((tex - tex.min()) / (tex.max() - tex.min()) * 255).astype(np.uint8)
    return np.repeat(tex[..., None], 3, axis=2)


@pytest.mark.parametrize(("method", "max_m", "max_deg"), [("sift", 1.0, 0.5), ("orb", 3.0, 2.0)])
def test_recovers_the_query_pose(texture, method, max_m, max_deg):
    T_ref = _pose([80.0, -70.0, 120.0])
    T_query = _pose([84.0, -66.0, 123.0], tilt=0.05)
    ref_rgb, ref_depth = _render_plane(texture, T_ref)
    query_rgb, _ = _render_plane(texture, T_query)
    result = feature_pnp(query_rgb, ref_rgb, ref_depth, K, T_ref, method=method)
    assert result.T_cw is not None and result.inliers >= 12
    err = pose_errors(result.T_cw[None], T_query[None])
    assert err["translation_m"][0] < max_m and err["rotation_deg"][0] < max_deg


def test_fails_cleanly_on_a_blank_pair():
    blank = np.zeros((240, 320, 3), np.uint8)
    result = feature_pnp(blank, blank, np.ones((240, 320), np.float32), K, np.eye(4))
    assert result.T_cw is None and result.inliers == 0
