"""Strapdown integrator and synthetic IMU: closed forms, an independent scipy attitude chain,
noise statistics, and dead reckoning on the real EuRoC IMU."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uavloc.geometry import quat_to_matrix
from uavloc.imu import (
    ImuCalibration,
    ImuData,
    ImuNoise,
    estimate_static_bias,
    integrate_strapdown,
    synthesize_imu,
)
from uavloc.imu.euroc import read_euroc_groundtruth, read_euroc_imu
from uavloc.imu.synthetic import Trajectory, figure_eight_flight


def test_constant_rate_and_acceleration_closed_form():
    # level body, yaw rate w about z; accelerometer reads gravity reaction + a constant body-x force
    n, dt, w = 2001, 0.005, 0.3
    t = np.arange(n) * dt
    gyro = np.tile([0.0, 0.0, w], (n, 1))
    accel = np.tile([0.0, 0.0, 9.81], (n, 1))
    s = integrate_strapdown(t, gyro, accel, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]))
    yaw = Rotation.from_quat(s.q[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 0]
    np.testing.assert_allclose(np.unwrap(yaw), w * t, atol=1e-9)
    np.testing.assert_allclose(s.p, 0, atol=1e-9)  # gravity exactly cancelled
    accel2 = accel.copy()
    accel2[:, 0] = 0.5  # constant world acceleration (no rotation)
    s = integrate_strapdown(
        t, np.zeros((n, 3)), accel2, np.zeros(3), np.array([1.0, 0, 0]), np.array([1.0, 0, 0, 0])
    )
    np.testing.assert_allclose(s.p[:, 0], t + 0.25 * t**2, atol=1e-9)


def test_attitude_chain_matches_scipy():
    rng = np.random.default_rng(0)
    n, dt = 500, 0.005
    gyro = rng.normal(0, 1.0, (n, 3))
    s = integrate_strapdown(
        np.arange(n) * dt, gyro, np.zeros((n, 3)), np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0])
    )
    R = Rotation.identity()
    for k in range(n - 1):
        R = R * Rotation.from_rotvec(gyro[k] * dt)
    np.testing.assert_allclose(quat_to_matrix(s.q[-1]), R.as_matrix(), atol=1e-10)


def test_noise_free_synthetic_imu_dead_reckons_onto_the_trajectory():
    traj = figure_eight_flight(20.0)
    imu, truth, _ = synthesize_imu(traj, noise=ImuNoise.zero())
    assert imu.rate_hz == pytest.approx(200.0)
    s = integrate_strapdown(imu.seconds(), imu.gyro, imu.accel, truth.p[0], truth.v[0], truth.q[0])
    assert np.abs(s.p - truth.p).max() < 1e-4
    R_err = np.swapaxes(s.R, 1, 2) @ quat_to_matrix(truth.q)
    assert np.abs(R_err - np.eye(3)).max() < 1e-9


def test_noise_statistics_follow_the_densities():
    t = np.arange(0, 200.0, 0.005)
    still = Trajectory(t, np.zeros((len(t), 3)), np.tile([1.0, 0, 0, 0], (len(t), 1)), np.zeros((len(t), 3)))
    noise = ImuNoise(1e-3, 1e-4, 2e-2, 1e-3, gyro_bias0=(0.01, 0, 0))
    imu, _, b = synthesize_imu(still, noise=noise, seed=3)
    white = imu.gyro - b["gyro"]
    assert white.std() == pytest.approx(1e-3 / np.sqrt(0.005), rel=0.03)
    assert (imu.accel - b["accel"] - [0, 0, 9.81]).std() == pytest.approx(2e-2 / np.sqrt(0.005), rel=0.03)
    steps = np.diff(b["accel"], axis=0)
    assert steps.std() == pytest.approx(1e-3 * np.sqrt(0.005), rel=0.03)
    assert b["gyro"][0, 0] == pytest.approx(0.01)
    bg, ba, R_ws = estimate_static_bias(
        ImuData(imu.t_ns, imu.gyro - b["gyro"] + [0.01, 0, 0], imu.accel - b["accel"]), 20.0
    )
    assert bg == pytest.approx([0.01, 0, 0], abs=1e-3) and np.allclose(R_ws, np.eye(3), atol=2e-3)


def test_calibration_rotates_and_removes_bias():
    R = Rotation.from_euler("xyz", [10, -20, 30], degrees=True).as_matrix()
    imu = ImuData([0, 1], [[1.0, 2, 3], [0, 0, 1]], [[0.5, 0, 9.8], [0, 0, 9.8]])
    cal = ImuCalibration(R_bs=R, gyro_bias=np.array([0.1, 0, 0]), accel_bias=np.array([0, 0.2, 0]))
    out = cal.apply(imu)
    np.testing.assert_allclose(out.gyro[0], R @ [0.9, 2, 3])
    np.testing.assert_allclose(out.accel[1], R @ [0, -0.2, 9.8])


def test_real_euroc_dead_reckoning_short_horizon(shared_data):
    mav0 = shared_data / "euroc_v102" / "mav0"
    gt = read_euroc_groundtruth(mav0)
    imu = read_euroc_imu(mav0).slice_time(gt.t_ns[0], gt.t_ns[0] + int(2.0e9) + 1)
    s = integrate_strapdown(
        imu.seconds(gt.t_ns[0]), imu.gyro, imu.accel, gt.p[0], gt.v[0], gt.q[0], gt.bg[0], gt.ba[0]
    )
    j = np.searchsorted(gt.t_ns, imu.t_ns[-1])
    assert gt.t_ns[j] == imu.t_ns[-1]
    err = np.linalg.norm(s.p[-1] - gt.p[j])
    assert err < 0.2  # measured 0.09 m after 2 s with the ground-truth biases
    ang = np.linalg.norm(Rotation.from_matrix(s.R[-1].T @ quat_to_matrix(gt.q[j])).as_rotvec())
    assert np.degrees(ang) < 1.0
