"""Error-state EKF: the transition Jacobian against finite differences, the update against the textbook
formulas, gating, SPD over a long real-IMU run, and late measurements equal to on-time ones."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.errors import InputError
from uavloc.geometry import quat_to_matrix, rotvec_to_quat, so3_exp, so3_log
from uavloc.imu import read_euroc_groundtruth, read_euroc_imu
from uavloc.imu.synthetic import Trajectory
from uavloc.navigation.eskf import EkfNoise, ErrorStateEKF
from uavloc.navigation.evaluation import (
    SimulatedUpdates,
    dead_reckoning,
    run_fusion,
    simulate_pose_updates,
    trajectory_errors,
)
from uavloc.navigation.fusion import DelayedFusion, PoseMeasurement, PositionMeasurement


def _filter(seed=0):
    rng = np.random.default_rng(seed)
    ekf = ErrorStateEKF(EkfNoise())
    ekf.initialize(0.0, rng.normal(size=3), rng.normal(size=3), rotvec_to_quat(rng.normal(size=3)),
                   ba=rng.normal(0, 0.1, 3), bg=rng.normal(0, 0.01, 3))  # fmt: skip
    return ekf, rng


def _error(a, b):
    """Error state b - a in the filter's convention (right attitude error)."""
    return np.concatenate([b.p - a.p, b.v - a.v, so3_log(a.R.T @ b.R), b.ba - a.ba, b.bg - a.bg])


def _inject(s, dx):
    s = s.copy()
    s.p, s.v, s.R = s.p + dx[0:3], s.v + dx[3:6], s.R @ so3_exp(dx[6:9])
    s.ba, s.bg = s.ba + dx[9:12], s.bg + dx[12:15]
    return s


def test_transition_jacobian_matches_finite_differences():
    ekf, rng = _filter()
    gyro, accel, dt = rng.normal(0, 1, 3), rng.normal(0, 3, 3) + [0, 0, 9.81], 0.005
    x0 = ekf.snapshot()
    ekf.state.P = np.eye(15)
    ekf.noise = EkfNoise(0, 0, 0, 0)
    ekf.predict(gyro, accel, dt)
    F = ekf.state.P  # F I F^T with zero Q ... recover F by propagating perturbations instead:
    ekf.restore(x0)
    ekf.predict(gyro, accel, dt)
    x1 = ekf.snapshot()
    eps = 1e-6
    F_num = np.zeros((15, 15))
    for i in range(15):
        dx = np.zeros(15)
        dx[i] = eps
        ekf.restore(_inject(x0, dx))
        ekf.predict(gyro, accel, dt)
        F_num[:, i] = _error(x1, ekf.state) / eps
    ekf.restore(x0)
    ekf.state.P = np.eye(15)
    ekf.predict(gyro, accel, dt)
    np.testing.assert_allclose(ekf.state.P, F_num @ F_num.T, atol=2e-6)
    assert F is not None


def test_position_update_equals_textbook_kalman():
    ekf, rng = _filter(1)
    A = rng.normal(size=(15, 15))
    ekf.state.P = A @ A.T * 0.01 + np.eye(15) * 1e-3
    P0, p0 = ekf.state.P.copy(), ekf.state.p.copy()
    z, R = p0 + [0.05, -0.02, 0.01], np.diag([0.01, 0.02, 0.03]) ** 2
    res = ekf.update_position(z, R)
    H = np.zeros((3, 15))
    H[:, :3] = np.eye(3)
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    assert res.accepted
    np.testing.assert_allclose(ekf.state.p, p0 + K[:3] @ (z - p0), atol=1e-12)
    P_ref = (np.eye(15) - K @ H) @ P0
    # the reset Jacobian G ~ I - [dtheta/2]x only touches the attitude block at second order
    np.testing.assert_allclose(ekf.state.P[:3, :3], P_ref[:3, :3], atol=1e-9)
    assert res.mahalanobis2 == pytest.approx((z - p0) @ np.linalg.solve(H @ P0 @ H.T + R, z - p0))


def test_pose_update_pulls_towards_measurement_and_gate_rejects_outliers():
    ekf, _ = _filter(2)
    s = ekf.state
    R_true = s.R @ so3_exp([0.01, -0.02, 0.015])
    res = ekf.update_pose(s.p + 0.02, R_true, np.r_[np.full(3, 0.01), np.full(3, 0.005)])
    assert res.accepted and res.dof == 6
    assert np.linalg.norm(so3_log(ekf.state.R.T @ R_true)) < 0.01
    before = ekf.snapshot()
    bad = ekf.update_position(ekf.state.p + [5.0, 0, 0], np.full(3, 0.05))
    assert not bad.accepted and bad.mahalanobis2 > bad.gate
    np.testing.assert_array_equal(ekf.state.p, before.p)  # a gated measurement changes nothing


@pytest.fixture(scope="module")
def euroc(shared_data):
    mav0 = shared_data / "euroc_v102" / "mav0"
    gt = read_euroc_groundtruth(mav0)
    t0 = int(gt.t_ns[0])
    imu = read_euroc_imu(mav0).slice_time(t0, t0 + int(20e9))
    return imu, imu.seconds(t0), Trajectory.from_groundtruth(gt, t0), gt


def test_real_imu_fusion_long_run_is_accurate_consistent_and_spd(euroc):
    imu, t, truth, gt = euroc
    ekf = ErrorStateEKF(EkfNoise(inflation=5.0))
    ekf.initialize(0.0, gt.p[0], gt.v[0], gt.q[0], 0.05, 0.05, np.radians(1), 0.2, 0.02)
    meas = simulate_pose_updates(truth, SimulatedUpdates(dropout=0.2, outlier_rate=0.03, latency_s=0.05))
    meas = [m for m in meas if m[0] < t[-1]]
    run = run_fusion(imu, t, ekf, meas)
    err = trajectory_errors(t, run.p, run.q, truth, run.P_pose)
    assert err["position_rmse_m"] < 2 * 0.05  # goal: within 2x the update noise (measured 0.03 m)
    assert err["attitude_rmse_deg"] < 2 * 1.0
    assert run.spd_repairs == 0 and run.min_eig > 0 and run.max_asym == 0
    assert 2.0 < err["mean_nees_6dof"] < 15.0  # 6 for a perfectly consistent filter (measured ~8)
    ms = [m for _, m in meas]
    p_true = truth.resample(np.array([m.t for m in ms])).p
    outliers = [m for m, p in zip(ms, p_true) if np.linalg.norm(m.p - p) > 0.5]
    assert outliers and all(not m.result.accepted for m in outliers)  # every 1 m outlier was gated
    p_dr, _ = dead_reckoning(imu, t, gt.p[0], gt.v[0], gt.q[0])
    assert np.linalg.norm(p_dr[-1] - truth.resample(t[-1:]).p[0]) > 20 * err["position_rmse_m"]


def test_late_and_out_of_order_measurements_equal_on_time_fusion(euroc):
    imu, t, truth, gt = euroc
    n = 600  # 3 s
    base = simulate_pose_updates(
        truth, SimulatedUpdates(latency_s=0.0, dropout=0.0, position_only_rate=0.3, seed=4)
    )
    base = [(a, m) for a, m in base if a < t[n - 1]]

    def run(latencies):
        ekf = ErrorStateEKF(EkfNoise(inflation=5.0))
        ekf.initialize(0.0, gt.p[0], gt.v[0], gt.q[0])
        fusion = DelayedFusion(ekf, buffer_s=0.5)
        cls = {PoseMeasurement: lambda m: PoseMeasurement(m.t, m.p, m.R_wb, m.cov),
               PositionMeasurement: lambda m: PositionMeasurement(m.t, m.p, m.cov)}  # fmt: skip
        events = sorted(
            ((m.t + lat, i, cls[type(m)](m)) for i, ((_, m), lat) in enumerate(zip(base, latencies)))
        )
        j = 0
        for i in range(n):
            while j < len(events) and events[j][0] <= t[i]:
                fusion.add_measurement(events[j][2])
                j += 1
            fusion.add_imu(t[i], imu.gyro[i], imu.accel[i])
        for _, _, m in events[j:]:  # arriving after the last IMU sample: still inside the buffer
            fusion.add_measurement(m)
        return ekf.snapshot(), fusion

    on_time, _ = run(np.zeros(len(base)))
    rng = np.random.default_rng(0)
    late, fusion = run(rng.uniform(0.0, 0.2, len(base)))  # random latencies reorder the arrivals
    assert fusion.replays > 0
    np.testing.assert_allclose(late.p, on_time.p, atol=1e-9)
    np.testing.assert_allclose(late.R, on_time.R, atol=1e-9)
    np.testing.assert_allclose(late.P, on_time.P, atol=1e-12)
    # early: a measurement stamped up to 30 ms after the newest IMU sample (a real-time loop whose
    # IMU thread lags) is moved into its own interval when those samples arrive
    early, fusion_early = run(rng.uniform(-0.03, 0.0, len(base)))
    assert fusion_early.replays > 0
    np.testing.assert_allclose(early.p, on_time.p, atol=1e-9)
    np.testing.assert_allclose(early.R, on_time.R, atol=1e-9)
    np.testing.assert_allclose(early.P, on_time.P, atol=1e-12)
    ekf = fusion.ekf
    assert fusion.add_measurement(PositionMeasurement(ekf.t - 2.0, ekf.state.p, np.full(3, 0.05))) is None
    assert fusion.dropped_late == 1
    pred = fusion.state_at(ekf.t - 0.1)
    assert abs(pred.t - (ekf.t - 0.1)) < 1e-12 and ekf.state.t == late.t
    assert np.allclose(quat_to_matrix(late.q), late.R)


def test_landmark_update_gates_each_point_on_its_own():
    ekf, rng = _filter(5)
    s = ekf.state
    lever = rng.normal(0, 1.0, (4, 3))
    pts = s.p + lever @ s.R.T + rng.normal(0, 0.01, (4, 3))
    ref = ErrorStateEKF(EkfNoise())
    ref.restore(ekf.snapshot())
    ref.update_points(pts[:3], lever[:3], 0.05)
    bad = pts.copy()
    bad[3] += [3.0, 0.0, 0.0]  # a wrong match 3 m off
    res = ekf.update_points(bad, lever, 0.05)
    assert res.accepted and res.dof == 9  # the three good points only
    np.testing.assert_allclose(ekf.state.p, ref.state.p, atol=1e-12)
    np.testing.assert_allclose(ekf.state.P, ref.state.P, atol=1e-14)


def test_consider_update_corrects_only_the_masked_states_with_the_joseph_covariance():
    """Schmidt-Kalman: gain rows of the other states zeroed; covariance from the Joseph form for that
    gain (float64 reference written out here); attitude and biases keep their estimates."""
    from uavloc.navigation.eskf import POSITION_VELOCITY

    ekf, rng = _filter(7)
    A = rng.normal(size=(15, 15))
    ekf.state.P = A @ A.T * 0.01 + np.eye(15) * 1e-3
    s0 = ekf.snapshot()
    lever = rng.normal(0, 1.0, (1, 3))
    pts = s0.p + lever @ s0.R.T + [[0.04, -0.03, 0.02]]
    res = ekf.update_points(pts, lever, 0.05, states=POSITION_VELOCITY)
    assert res.accepted
    H = np.zeros((3, 15))
    H[:, 0:3] = np.eye(3)
    H[:, 6:9] = -s0.R @ np.array([[0, -lever[0, 2], lever[0, 1]], [lever[0, 2], 0, -lever[0, 0]],
                                  [-lever[0, 1], lever[0, 0], 0]])  # fmt: skip
    R = np.eye(3) * 0.05**2
    K = s0.P @ H.T @ np.linalg.inv(H @ s0.P @ H.T + R)
    K[6:] = 0.0
    y = (pts - (s0.p + lever @ s0.R.T)).ravel()
    np.testing.assert_allclose(ekf.state.p, s0.p + K[0:3] @ y, atol=1e-12)
    np.testing.assert_allclose(ekf.state.v, s0.v + K[3:6] @ y, atol=1e-12)
    np.testing.assert_allclose(ekf.state.R, s0.R, atol=1e-14)  # re-orthonormalised only
    np.testing.assert_array_equal(ekf.state.ba, s0.ba)
    np.testing.assert_array_equal(ekf.state.bg, s0.bg)
    I_KH = np.eye(15) - K @ H
    np.testing.assert_allclose(ekf.state.P, I_KH @ s0.P @ I_KH.T + K @ R @ K.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(ekf.state.P) > 0)
    # the considered states' own covariance block is untouched
    np.testing.assert_allclose(ekf.state.P[6:, 6:], s0.P[6:, 6:], atol=1e-12)
    # without the mask: the full update, which moves the attitude too
    full = ErrorStateEKF(EkfNoise())
    full.restore(s0)
    full.update_points(pts, lever, 0.05)
    assert np.abs(so3_log(s0.R.T @ full.state.R)).max() > 1e-6


def test_landmark_update_with_per_point_covariances_equals_textbook_kalman():
    """A [M, 3, 3] covariance per point (a surface fit's): the update is the block-diagonal Kalman one."""
    ekf, rng = _filter(7)
    s0 = ekf.snapshot()
    lever = rng.normal(0, 1.0, (2, 3))
    pts = s0.p + lever @ s0.R.T + rng.normal(0, 0.03, (2, 3))
    A = rng.normal(size=(2, 3, 3))
    cov = np.einsum("mij,mkj->mik", A, A) * 0.01 + np.eye(3) * 1e-4  # SPD, anisotropic
    assert ekf.update_points(pts, lever, cov).accepted
    H = np.zeros((6, 15))
    for i in range(2):
        H[3 * i : 3 * i + 3, 0:3] = np.eye(3)
        x, y, z = lever[i]
        H[3 * i : 3 * i + 3, 6:9] = -s0.R @ np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    R = np.zeros((6, 6))
    R[:3, :3], R[3:, 3:] = cov[0], cov[1]
    K = s0.P @ H.T @ np.linalg.inv(H @ s0.P @ H.T + R)
    y = (pts - (s0.p + lever @ s0.R.T)).ravel()
    dx = K @ y
    np.testing.assert_allclose(ekf.state.p, s0.p + dx[0:3], atol=1e-10)
    I_KH = np.eye(15) - K @ H
    G = np.eye(15)  # the error reset after injecting the attitude (the filter's module docstring)
    t = dx[6:9] / 2
    G[6:9, 6:9] -= np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    np.testing.assert_allclose(ekf.state.P, G @ (I_KH @ s0.P @ I_KH.T + K @ R @ K.T) @ G.T, atol=1e-10)
    # one sigma per point is the isotropic case of the same thing
    a, b = ErrorStateEKF(EkfNoise()), ErrorStateEKF(EkfNoise())
    a.restore(s0), b.restore(s0)
    a.update_points(pts, lever, [0.05, 0.08])
    b.update_points(pts, lever, np.stack([np.eye(3) * 0.05**2, np.eye(3) * 0.08**2]))
    np.testing.assert_allclose(a.state.P, b.state.P, atol=1e-14)
    with pytest.raises(InputError, match="sigma_m of shape"):
        a.update_points(pts, lever, np.eye(3))
