"""Target lifting on the rendered surface against the depth rendered at the estimated pose itself."""

from __future__ import annotations

import numpy as np

from uavloc.geometry import LocalFrame
from uavloc.geometry.se3 import se3_exp
from uavloc.localization.targets import geolocate, lift_pixels


def _backproject(uv, depth, camera, T_cw):
    u, v = np.round(uv).astype(int).T
    z = depth[v, u].astype(np.float64)
    xn = np.c_[(uv[:, 0] - camera.cx) / camera.fx, (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))]
    return (xn * z[:, None] - T_cw[:3, 3]) @ T_cw[:3, :3]


def test_lifting_through_a_nearby_reference_matches_rendering_at_the_pose(flight, terrain_scene, renderer):
    camera, poses, _, depths = flight
    scene, _ = terrain_scene
    T_est = poses[5]
    T_ref = se3_exp(np.array([0.01, -0.008, 0.005, 3.0, -2.0, 1.5])) @ T_est  # the lagged render pose
    ref = renderer.render(scene, camera, T_ref)
    rng = np.random.default_rng(1)
    uv = np.c_[rng.integers(10, 118, 40), rng.integers(30, 86, 40)].astype(np.float64)  # pixel centres
    points, status = lift_pixels(uv, camera, T_est, ref.depth, T_ref)
    ok = status == 0
    assert ok.mean() > 0.9
    truth = _backproject(uv, depths[5], camera, T_est)  # depth rendered at the estimated pose
    err = np.linalg.norm(points[ok] - truth[ok], axis=1)
    assert np.median(err) < 0.3 and err.max() < 2.0  # metres, at ~150-200 m range


def test_outside_and_sky_pixels_are_reported_not_lifted(flight):
    camera, poses, _, depths = flight
    depth = depths[0].copy()
    depth[:20] = 0  # a sky band
    uv = np.array([[-5.0, 40.0], [60.0, 5.0], [60.0, 60.0]])
    lifted = geolocate(uv, camera, poses[0], depth, poses[0], LocalFrame.from_deg(47.0, 8.0, 500.0))
    assert lifted.reasons[0] == "pixel outside the image"
    assert "no depth" in lifted.reasons[1]
    assert lifted.valid.tolist() == [False, False, True]
    assert np.all(np.isnan(lifted.enu[:2])) and np.all(np.isfinite(lifted.wgs84[2]))
    assert abs(lifted.wgs84[2, 0] - 47.0) < 0.01 and abs(lifted.wgs84[2, 1] - 8.0) < 0.01
