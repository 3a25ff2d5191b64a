"""uavloc.geometry.frames: axis conventions by concrete directions, scipy for attitudes, round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uavloc.geometry import PinholeCamera, frames, transform_points

SETTINGS = settings(max_examples=60, deadline=None)
DEG = np.pi / 180


def test_enu_ned_swap():
    np.testing.assert_array_equal(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(frames.ned_to_enu(frames.enu_to_ned([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(frames.R_ENU_NED @ [1.0, 0, 0], [0, 1.0, 0])  # north is ENU y
    with pytest.raises(ValueError):
        frames.R_ENU_NED[0, 0] = 5.0  # constants are read-only


def test_forward_camera_axes():
    R_cb = frames.R_BC_FORWARD.T
    np.testing.assert_array_equal(R_cb @ [0, 1, 0], [1, 0, 0])  # x_c = y_b (right)
    np.testing.assert_array_equal(R_cb @ [0, 0, 1], [0, 1, 0])  # y_c = z_b (down)
    np.testing.assert_array_equal(R_cb @ [1, 0, 0], [0, 0, 1])  # z_c = x_b (forward)
    assert np.linalg.det(frames.R_BC_FORWARD) == pytest.approx(1.0)
    np.testing.assert_allclose(frames.gimbal_R_bc(pitch=-np.pi / 2), frames.R_BC_NADIR, atol=1e-15)
    np.testing.assert_allclose(frames.gimbal_R_bc(), frames.R_BC_FORWARD, atol=0)


def test_attitude_directions():
    def forward(yaw, pitch, roll):
        return frames.attitude_to_R_enu_body(yaw, pitch, roll) @ [1.0, 0, 0]

    np.testing.assert_allclose(forward(0, 0, 0), [0, 1, 0], atol=1e-15)  # yaw 0 = north
    np.testing.assert_allclose(forward(90 * DEG, 0, 0), [1, 0, 0], atol=1e-15)  # yaw 90 = east
    assert forward(0, 10 * DEG, 0)[2] > 0  # positive pitch = nose up
    right = frames.attitude_to_R_enu_body(0, 0, 10 * DEG) @ [0, 1.0, 0]
    assert right[2] < 0  # positive roll = right wing down
    down = frames.attitude_to_R_enu_body(0.3, 0.2, 0.1) @ [0, 0, 1.0]
    assert down[2] < 0


def test_attitude_vs_scipy_intrinsic_zyx():
    rng = np.random.default_rng(0)
    ypr = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (500, 3))
    R_nb = Rotation.from_euler("ZYX", ypr).as_matrix()
    np.testing.assert_allclose(frames.attitude_to_R_ned_body(*ypr.T), R_nb, atol=1e-14)
    R_wb = frames.attitude_to_R_enu_body(*ypr.T)
    np.testing.assert_allclose(np.stack(frames.R_enu_body_to_attitude(R_wb), axis=-1), ypr, atol=1e-12)


def test_level_forward_camera_sees_the_point_ahead_at_the_principal_point():
    cam = PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)
    T_cw = frames.T_cw_from_attitude(np.array([10.0, 20.0, 300.0]), 90 * DEG, 0.0, 0.0)
    p_c = transform_points(T_cw, np.array([[110.0, 20.0, 300.0], [110.0, 20.0, 290.0], [110.0, 30.0, 300.0]]))
    uv, valid = cam.project(p_c)
    assert valid.all()
    np.testing.assert_allclose(uv[0], [cam.cx, cam.cy], atol=1e-9)
    assert uv[1, 1] > cam.cy  # lower in the world = lower in the image (y down)
    assert uv[2, 0] < cam.cx  # heading east, north is to the left


def test_nadir_camera_looks_down_with_forward_at_image_top():
    cam = PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)
    T_cw = frames.T_cw_from_attitude(np.zeros(3), 0.0, 0.0, 0.0, R_bc=frames.R_BC_NADIR)
    uv, valid = cam.project(transform_points(T_cw, np.array([[0.0, 0.0, -100.0], [0.0, 10.0, -100.0]])))
    assert valid.all()
    np.testing.assert_allclose(uv[0], [cam.cx, cam.cy], atol=1e-9)
    assert uv[1, 1] < cam.cy and uv[1, 0] == pytest.approx(cam.cx)  # north (forward) is up


def test_lever_arm_places_the_camera_centre():
    pos = np.array([5.0, -3.0, 120.0])
    yaw, pitch, roll = 0.4, -0.1, 0.05
    t_bc = np.array([0.3, -0.1, 0.2])
    R_bc = frames.gimbal_R_bc(0.1, -0.6, 0.0)
    T_cw = frames.T_cw_from_attitude(pos, yaw, pitch, roll, R_bc, t_bc)
    centre = -T_cw[:3, :3].T @ T_cw[:3, 3]
    R_wb = frames.attitude_to_R_enu_body(yaw, pitch, roll)
    np.testing.assert_allclose(centre, pos + R_wb @ t_bc, atol=1e-12)
    np.testing.assert_allclose(T_cw[:3, :3], (R_wb @ R_bc).T, atol=1e-15)


angle = st.floats(-np.pi, np.pi)
pitch_ok = st.floats(-1.5, 1.5)
coord = st.floats(-5000.0, 5000.0)


@SETTINGS
@given(coord, coord, coord, angle, pitch_ok, angle, angle, pitch_ok, st.floats(-2.0, 2.0))
def test_property_camera_body_round_trip(x, y, z, yaw, pitch, roll, g_yaw, g_pitch, arm):
    pos = np.array([x, y, z])
    R_bc = frames.gimbal_R_bc(g_yaw, g_pitch, 0.0)
    t_bc = np.array([arm, -arm / 2, 0.1])
    T_cw = frames.T_cw_from_attitude(pos, yaw, pitch, roll, R_bc, t_bc)
    pos2, yaw2, pitch2, roll2 = frames.attitude_from_T_cw(T_cw, R_bc, t_bc)
    np.testing.assert_allclose(pos2, pos, atol=1e-8)
    np.testing.assert_allclose(
        frames.attitude_to_R_enu_body(yaw2, pitch2, roll2),
        frames.attitude_to_R_enu_body(yaw, pitch, roll),
        atol=1e-12,
    )
    T_wb = frames.T_wb_from_attitude(pos, yaw, pitch, roll)
    np.testing.assert_allclose(
        frames.T_wb_from_T_cw(frames.T_cw_from_T_wb(T_wb, R_bc, t_bc), R_bc, t_bc), T_wb, atol=1e-9
    )


def test_batched_attitudes():
    yaw = np.linspace(-3, 3, 7)
    T = frames.T_cw_from_attitude(np.zeros((7, 3)), yaw, 0.1, -0.2)
    assert T.shape == (7, 4, 4)
    pos, y, p, r = frames.attitude_from_T_cw(T)
    np.testing.assert_allclose(y, yaw, atol=1e-12)
    np.testing.assert_allclose(p, 0.1, atol=1e-12)
    np.testing.assert_allclose(r, -0.2, atol=1e-12)
