"""Flights: Table-2 per-frame limits, 30 fps, the pitch convention, barrel-roll structure; approaches."""

from __future__ import annotations

import numpy as np
import pytest

from datasets.synth.approach import (
    FT,
    ApproachConfig,
    LandNetCalibration,
    body_T_wb,
    camera_T_cw,
    make_approach,
)
from datasets.synth.flights import (
    FLIGHT_KINDS,
    FPS,
    MotionLimits,
    Trajectory,
    check_limits,
    frame_motion,
    make_flight,
)
from datasets.synth.world.plan import Runway
from uavloc.errors import ConfigError
from uavloc.geometry import LocalFrame, invert, split_pose


@pytest.mark.parametrize("kind", FLIGHT_KINDS)
@pytest.mark.parametrize("altitude", [100.0, 200.0, 500.0, 800.0])
def test_flights_stay_within_the_dji_limits(kind, altitude):
    for seed in range(3):
        tr = make_flight(kind, 900, np.array([10.0, -20.0, 5.0]), altitude, np.random.default_rng(seed))
        check_limits(tr)  # raises on any violation
        m = frame_motion(tr)
        lim = MotionLimits()
        assert m["yaw_deg"].max() <= lim.yaw_deg and m["horizontal_m"].max() <= lim.horizontal_m
        assert np.allclose(np.diff(tr.t), 1 / FPS)
        assert np.all(np.degrees(tr.pitch) >= 20 - 1e-9) and np.all(np.degrees(tr.pitch) <= 90 + 1e-9)
        height = tr.position[:, 2] - 5.0
        assert np.all(np.abs(height - altitude) <= 45.0)


def test_limit_check_names_the_violation():
    t = np.arange(10) / FPS
    fast = Trajectory(
        t, np.stack([t * 40.0, 0 * t, 0 * t + 100], 1), 0 * t, np.full(10, 1.0), 0 * t, "cruise"
    )
    with pytest.raises(ConfigError, match="horizontal"):
        check_limits(fast)
    spin = Trajectory(
        t, np.zeros((10, 3)), np.radians(10.0) * np.arange(10), np.full(10, 1.0), 0 * t, "orbit"
    )
    with pytest.raises(ConfigError, match="yaw"):
        check_limits(spin)
    with pytest.raises(ConfigError, match="100..800"):
        make_flight("cruise", 10, np.zeros(3), 50.0, np.random.default_rng(0))


def test_pitch_is_the_depression_below_the_horizon():
    t = np.zeros(3)
    heading = np.radians([0.0, 90.0, 0.0])
    pitch = np.radians([90.0, 20.0, 45.0])
    tr = Trajectory(t, np.zeros((3, 3)), heading, pitch, np.zeros(3))
    R_wc = split_pose(invert(tr.T_cw()))[0]
    axis = R_wc[:, :, 2]  # optical axis in ENU
    assert np.allclose(axis[0], [0, 0, -1], atol=1e-12)  # nadir
    assert (
        np.isclose(np.degrees(np.arcsin(-axis[1, 2])), 20.0) and axis[1, 0] > 0.9
    )  # 20 deg down, looking east
    assert np.isclose(np.degrees(np.arcsin(-axis[2, 2])), 45.0) and axis[2, 1] > 0.7  # looking north
    # image right stays horizontal (no roll)
    assert np.allclose(R_wc[:, 2, 0], 0, atol=1e-12)


def test_barrel_roll_orbits_at_a_fixed_radius_with_stepped_pitch():
    centre = np.array([100.0, 50.0, 0.0])
    tr = make_flight("barrel_roll", 900, centre, 300.0, np.random.default_rng(4))
    r = np.hypot(tr.position[:, 0] - centre[0], tr.position[:, 1] - centre[1])
    assert np.ptp(r) < 1e-6
    plateaus = np.unique(np.round(np.degrees(tr.pitch), 3))
    assert len(plateaus) >= 3
    z = tr.position[:, 2]
    assert np.ptp(z) > 10  # up-and-down arcs


def test_approach_follows_the_glide_slope_to_touchdown():
    rw = Runway(0.0, 0.0, np.radians(2.0), 2400.0, 45.0, 3.0)
    cfg = ApproachConfig()
    ap = make_approach(rw, 400, np.random.default_rng(0), cfg)
    assert np.isclose(ap.height[0], 515 * FT) and np.isclose(ap.height[-1], 0.0)
    along = (ap.position[:, :2] - rw.point(0)) @ rw.axis
    d = cfg.touchdown_m - along
    mid = slice(50, 300)
    assert np.allclose(np.degrees(np.arctan2(ap.height[mid], d[mid])), 3.0, atol=0.01)
    fps = (len(ap.t) - 1) / ap.t[-1]
    assert 5 < fps < 12  # 400 frames over ~45 s; 1400 frames give ~30 fps
    frame = LocalFrame.from_deg(48.1, 11.3, 540.0)
    calib = LandNetCalibration()
    T_cw = camera_T_cw(body_T_wb(frame, ap), calib)
    R_wc, c = split_pose(invert(T_cw))
    # the camera looks forward and a little down, ~12 m ahead of the... lever arm from the IMU
    assert np.all(R_wc[:, :, 2] @ np.append(rw.axis, 0) > 0.95)
    assert np.allclose(np.linalg.norm(c - ap.position, axis=1), np.linalg.norm(calib.t_bc), atol=1e-9)
    cam = calib.camera()
    assert (cam.width, cam.height, cam.fx, cam.fy) == (640, 512, 1010.7, 1009.5) and cam.has_distortion
