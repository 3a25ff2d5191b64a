"""The PiLoT pose convention: round trip, and agreement with an independent construction (scipy + pymap3d)."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from uavloc.errors import InputError
from uavloc.geometry import LocalFrame, invert, split_pose
from uavloc.sequence.poses import T_cw_to_pilot_pose, pilot_euler_to_R_enu_cam, pilot_pose_to_T_cw

FRAME = LocalFrame.from_deg(22.2078, 114.2604, 12.0)


def _random_poses(rng, n=50):
    lon = 114.2604 + rng.uniform(-0.02, 0.02, n)
    lat = 22.2078 + rng.uniform(-0.02, 0.02, n)
    alt = rng.uniform(50, 900, n)
    roll = rng.uniform(-10, 10, n)
    pitch = rng.uniform(0, 80, n)
    yaw = rng.uniform(-180, 180, n)
    return lon, lat, alt, roll, pitch, yaw


def test_round_trip():
    rng = np.random.default_rng(0)
    vals = _random_poses(rng)
    T = pilot_pose_to_T_cw(FRAME, *vals)
    back = T_cw_to_pilot_pose(FRAME, T)
    for a, b, tol in zip(vals, back, (1e-10, 1e-10, 1e-6, 1e-9, 1e-9, 1e-9)):
        d = np.asarray(a) - np.asarray(b)
        if tol == 1e-9:
            d = (d + 180) % 360 - 180
        assert np.max(np.abs(d)) < tol


def test_matches_the_pilot_code_built_independently():
    """PiLoT: R_c2w(ECEF) = R_enu_in_ecef(lon, lat) @ from_euler('xyz', [pitch, roll, yaw]), then y/z columns
    negated for OpenCV; t_c2w = WGS84 -> ECEF. Here that is rebuilt with scipy and pymap3d only."""
    rng = np.random.default_rng(1)
    lon, lat, alt, roll, pitch, yaw = _random_poses(rng, 20)
    T = pilot_pose_to_T_cw(FRAME, lon, lat, alt, roll, pitch, yaw)
    R_wc, c = split_pose(invert(T))
    lat0, lon0, h0 = 22.2078, 114.2604, 12.0
    for i in range(20):
        R_gl = Rotation.from_euler("xyz", [pitch[i], roll[i], yaw[i]], degrees=True).as_matrix()
        R_cv = R_gl @ np.diag([1.0, -1.0, -1.0])
        centre_ecef = np.array(pymap3d.geodetic2ecef(lat[i], lon[i], alt[i]))
        # camera axes as ECEF directions: ENU basis at the camera's own lat/lon (pymap3d enu2ecef of unit vectors)
        basis = np.array(
            [
                np.array(pymap3d.enu2ecef(*e, lat[i], lon[i], 0.0))
                - np.array(pymap3d.geodetic2ecef(lat[i], lon[i], 0.0))
                for e in np.eye(3)
            ]
        ).T
        R_ecef_cam = basis @ R_cv
        # into the map's ENU: a point 1 m along each camera axis and the centre
        c_map = np.array(pymap3d.ecef2enu(*centre_ecef, lat0, lon0, h0))
        assert np.allclose(c_map, c[i], atol=2e-6)
        for k in range(3):
            tip = np.array(pymap3d.ecef2enu(*(centre_ecef + R_ecef_cam[:, k]), lat0, lon0, h0))
            assert np.allclose(tip - c_map, R_wc[i][:, k], atol=1e-6)


def test_meaning_of_the_angles():
    R = pilot_euler_to_R_enu_cam(0.0, 0.0, 0.0)  # nadir, image right = east, image down = south
    assert np.allclose(R, [[1, 0, 0], [0, -1, 0], [0, 0, -1]])
    axis = pilot_euler_to_R_enu_cam(0.0, 90.0, 0.0)[:, 2]
    assert np.allclose(axis, [0, 1, 0])  # pitch 90 = looking at the horizon, north
    axis = pilot_euler_to_R_enu_cam(0.0, 90.0, 90.0)[:, 2]
    assert np.allclose(axis, [-1, 0, 0])  # yaw turns counter-clockwise: west
    axis = pilot_euler_to_R_enu_cam(0.0, 60.0, -45.0)[:, 2]
    assert np.isclose(np.degrees(np.arcsin(-axis[2])), 30.0)  # 30 deg below the horizon
    assert np.isclose(np.degrees(np.arctan2(axis[0], axis[1])), 45.0)  # compass heading 45 = -yaw


def test_bad_values_are_refused():
    with pytest.raises(InputError, match="NaN"):
        pilot_pose_to_T_cw(FRAME, 114.2, 22.2, np.nan, 0, 0, 0)
    with pytest.raises(InputError, match="swapped"):
        pilot_pose_to_T_cw(FRAME, 22.2, 114.2, 100, 0, 0, 0)
