"""Runway frame (point A), camera <-> aircraft through the mount, WGS84 round trips, band RMSE."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, euler_to_matrix, geodetic_to_ecef, invert, make_pose, so3_exp
from uavloc.landing.metrics import BANDS, band_masks, band_rmse, body_errors, table3_markdown, table4_markdown
from uavloc.landing.pose import aircraft_T_rb, camera_as_forward_body, from_wgs84, to_wgs84
from uavloc.landing.runway import Runway

RUNWAY = Runway(48.1006, 11.2649, 520.0, heading_compass_deg=95.0, width_m=45.0)


def test_point_a_is_the_left_threshold_corner():
    lat, lon, alt = RUNWAY.point_a
    thr = RUNWAY.threshold_frame
    a_enu = thr.to_enu_deg(lat, lon, alt)
    assert np.isclose(np.linalg.norm(a_enu), 22.5, atol=1e-6) and abs(a_enu[2]) < 1e-4  # tangent offset
    d = np.append(RUNWAY.direction_enu, 0.0)
    assert abs(a_enu @ d) < 1e-6 and np.cross(d, a_enu)[2] > 0  # perpendicular, to the left of the heading
    # independent check in ECEF (geodetic formula, not the frame code)
    gap = geodetic_to_ecef(np.radians(lat), np.radians(lon), alt) - thr.origin_ecef
    assert np.isclose(np.linalg.norm(gap), 22.5, atol=1e-6)


def test_runway_transform_matches_the_ecef_route():
    other = LocalFrame.from_deg(48.09, 11.25, 500.0)
    p = np.array([[1200.0, -300.0, 80.0], [-50.0, 2500.0, 3.0]])
    T = RUNWAY.T_runway_from(other)
    via_ecef = RUNWAY.frame.ecef_to_enu(other.enu_to_ecef(p))
    assert np.allclose(p @ T[:3, :3].T + T[:3, 3], via_ecef, atol=1e-6)


def test_from_dict_names_the_missing_key():
    with pytest.raises(DataError, match="heading_compass_deg"):
        Runway.from_dict(
            {"threshold_lat_deg": 1, "threshold_lon_deg": 2, "threshold_alt_m": 3, "width_m": 45}
        )
    assert Runway.from_dict(RUNWAY.to_dict()) == RUNWAY


def test_wgs84_round_trip_and_mount():
    rng = np.random.default_rng(0)
    n = 5
    lat = 48.1 + rng.uniform(-0.02, 0.02, n)
    lon = 11.26 + rng.uniform(-0.03, 0.03, n)
    alt = 520 + rng.uniform(0, 150, n)
    yaw, pitch, roll = rng.uniform(0, 360, n), rng.uniform(-5, 5, n), rng.uniform(-20, 20, n)
    T_rb = from_wgs84(RUNWAY, lat, lon, alt, yaw, pitch, roll)
    back = to_wgs84(RUNWAY, T_rb)
    assert np.allclose(back.lat_deg, lat, atol=1e-10) and np.allclose(back.alt_m, alt, atol=1e-6)
    assert np.allclose(back.yaw_deg, yaw, atol=1e-8) and np.allclose(back.roll_deg, roll, atol=1e-8)
    T_bc = make_pose(so3_exp(np.array([0.1, -0.05, 0.02])), np.array([4.9, -0.06, -0.28]))
    T_rc = T_rb @ T_bc
    assert np.allclose(aircraft_T_rb(T_rc, T_bc), T_rb, atol=1e-9)
    # a level forward camera reads zero pitch and roll
    R_bc_fwd = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    level = from_wgs84(RUNWAY, lat[:1], lon[:1], alt[:1], [30.0], [0.0], [0.0]) @ make_pose(
        R_bc_fwd, np.zeros(3)
    )
    cam = to_wgs84(RUNWAY, camera_as_forward_body(level))
    assert np.allclose([cam.pitch_deg[0], cam.roll_deg[0], cam.yaw_deg[0]], [0, 0, 30], atol=1e-8)


def test_band_rmse_against_a_plain_computation():
    rng = np.random.default_rng(1)
    n = 40
    T_gt = make_pose(euler_to_matrix(rng.uniform(-0.3, 0.3, (n, 3)), "ZYX"), rng.normal(0, 100, (n, 3)))
    d_pos = rng.normal(0, 3, (n, 3))
    d_yaw = rng.normal(0, 0.01, n)
    T_est = T_gt.copy()
    T_est[:, :3, 3] += d_pos
    Rz = euler_to_matrix(np.stack([d_yaw, np.zeros(n), np.zeros(n)], -1), "ZYX")
    # a yaw perturbation about the NED down axis = ENU -z: R_est = Rz_enu(-d) R_gt
    T_est[:, :3, :3] = np.swapaxes(Rz, -1, -2) @ T_gt[:, :3, :3]
    h = np.linspace(530, 0, n)
    e = body_errors(T_est, T_gt)
    bands = band_rmse(e, h)
    masks = band_masks(h)
    assert sum(m.sum() for m in masks.values()) == n and set(bands) == {"all", *[b[0] for b in BANDS]}
    for name, m in masks.items():
        assert np.isclose(bands[name]["dx_m"], np.sqrt(np.mean(d_pos[m, 0] ** 2)))
        assert np.isclose(bands[name]["dz_m"], np.sqrt(np.mean(d_pos[m, 2] ** 2)))
    assert np.isclose(bands["all"]["dyaw_deg"], np.sqrt(np.mean(np.degrees(d_yaw) ** 2)), rtol=0.05)
    t3, t4 = table3_markdown({"LandNet": bands["all"]}), table4_markdown({"LandNet": bands})
    assert t3.count("\n") == 3 and "| LandNet |" in t3
    assert [line.split("|")[1].strip() for line in t4.splitlines()[2:]] == [b[0] for b in BANDS]


def test_invert_mount_is_consistent():
    T_bc = make_pose(so3_exp(np.array([0.02, -0.09, 0.001])), np.array([4.94, -0.06, -0.28]))
    assert np.allclose(aircraft_T_rb(np.eye(4)[None], T_bc)[0], invert(T_bc))
