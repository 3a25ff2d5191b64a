"""Run the EKF over an IMU log with visual updates simulated from ground truth, and score it.

This is the real-IMU check of the issue: EuRoC's 200 Hz IMU, pose updates drawn from the ground
truth at 30 Hz with noise (5 cm / 1 deg), capture-to-arrival latency, random dropouts and optional
gross outliers, against IMU-only dead reckoning from the same initial state. Scores: position and
attitude RMSE and the NEES (consistency: its mean over 6 dof is 6 for a consistent filter).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uavloc.geometry import quat_to_matrix, rotvec_to_quat, so3_log
from uavloc.imu.euroc import ImuData
from uavloc.imu.strapdown import integrate_strapdown
from uavloc.imu.synthetic import Trajectory

from .eskf import BA_IDX, BG_IDX, ErrorStateEKF
from .fusion import DelayedFusion, PoseMeasurement, PositionMeasurement

__all__ = [
    "SimulatedUpdates",
    "simulate_pose_updates",
    "FusionRun",
    "run_fusion",
    "trajectory_errors",
    "dead_reckoning",
]


@dataclass(frozen=True)
class SimulatedUpdates:
    """How visual updates are drawn from the ground truth."""

    rate_hz: float = 30.0
    sigma_p_m: float = 0.05
    sigma_theta_deg: float = 1.0
    latency_s: float = 0.05
    dropout: float = 0.1
    outlier_rate: float = 0.0
    outlier_m: float = 1.0
    position_only_rate: float = 0.0  # share of updates that carry only a position (fewer than 4 segments)
    start_s: float = 0.0
    seed: int = 0


def simulate_pose_updates(
    truth: Trajectory, cfg: SimulatedUpdates = SimulatedUpdates()
) -> list[tuple[float, object]]:
    """``(arrival time, measurement)`` pairs, sorted by arrival; truth times are the filter's seconds."""
    rng = np.random.default_rng(cfg.seed)
    t = np.arange(truth.t[0] + cfg.start_s, truth.t[-1], 1.0 / cfg.rate_hz)
    t = t[t > truth.t[0]]
    gt = truth.resample(t)
    keep = rng.random(len(t)) >= cfg.dropout
    sig_th = np.radians(cfg.sigma_theta_deg)
    noise_p = cfg.sigma_p_m * rng.standard_normal((len(t), 3))
    noise_th = sig_th * rng.standard_normal((len(t), 3))
    outlier = rng.random(len(t)) < cfg.outlier_rate
    direction = rng.standard_normal((len(t), 3))
    noise_p[outlier] += (
        cfg.outlier_m * direction[outlier] / np.linalg.norm(direction[outlier], axis=1, keepdims=True)
    )
    pos_only = rng.random(len(t)) < cfg.position_only_rate
    R_true = quat_to_matrix(gt.q)
    R_meas = R_true @ quat_to_matrix(rotvec_to_quat(noise_th))
    out = []
    for i in np.flatnonzero(keep):
        if pos_only[i]:
            m: object = PositionMeasurement(float(t[i]), gt.p[i] + noise_p[i], np.full(3, cfg.sigma_p_m))
        else:
            m = PoseMeasurement(
                float(t[i]),
                gt.p[i] + noise_p[i],
                R_meas[i],
                np.r_[np.full(3, cfg.sigma_p_m), np.full(3, sig_th)],
            )
        out.append((float(t[i]) + cfg.latency_s, m))
    return out


@dataclass
class FusionRun:
    """Filter output at every IMU sample (the online estimate) and the measurements it saw."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P_diag: np.ndarray
    P_pose: np.ndarray  # [N, 6, 6] covariance of (position, attitude)
    measurements: list = field(default_factory=list)
    min_eig: float = float("inf")
    max_asym: float = 0.0
    spd_repairs: int = 0
    dropped_late: int = 0
    replays: int = 0


def run_fusion(
    imu: ImuData,
    t_imu: np.ndarray,
    ekf: ErrorStateEKF,
    measurements: list[tuple[float, object]],
    buffer_s: float = 1.0,
) -> FusionRun:
    """Feed body-frame ``imu`` (times ``t_imu`` s) and ``(arrival, measurement)`` pairs to an initialised
    ``ekf`` in arrival order; records the state after every IMU sample."""
    fusion = DelayedFusion(ekf, buffer_s)
    n = len(t_imu)
    p, v, q, ba, bg, Pd = (np.empty((n, k)) for k in (3, 3, 4, 3, 3, 15))
    P_pose = np.empty((n, 6, 6))
    sel = np.r_[0:3, 6:9]
    j = 0
    min_eig, max_asym = np.inf, 0.0
    for i in range(n):
        while j < len(measurements) and measurements[j][0] <= t_imu[i]:
            fusion.add_measurement(measurements[j][1])
            s = ekf.state
            min_eig = min(min_eig, float(np.linalg.eigvalsh(s.P)[0]))
            max_asym = max(max_asym, float(np.abs(s.P - s.P.T).max()))
            j += 1
        fusion.add_imu(float(t_imu[i]), imu.gyro[i], imu.accel[i])
        s = ekf.state
        p[i], v[i], q[i], ba[i], bg[i] = s.p, s.v, s.q, s.ba, s.bg
        Pd[i] = np.diag(s.P)
        P_pose[i] = s.P[np.ix_(sel, sel)]
    return FusionRun(
        t_imu, p, v, q, ba, bg, Pd, P_pose, [m for _, m in measurements], min_eig, max_asym,
        ekf.spd_repairs, fusion.dropped_late, fusion.replays,
    )  # fmt: skip


def trajectory_errors(
    t: np.ndarray, p: np.ndarray, q: np.ndarray, truth: Trajectory, P_pose: np.ndarray | None = None
) -> dict:
    """Position / attitude error series and RMSE against ``truth`` resampled at ``t``; NEES if ``P_pose``."""
    gt = truth.resample(t)
    e_p = gt.p - p
    e_th = so3_log(np.swapaxes(quat_to_matrix(q), 1, 2) @ quat_to_matrix(gt.q))
    out = {
        "position_error": e_p,
        "attitude_error": e_th,
        "position_rmse_m": float(np.sqrt(np.mean(np.sum(e_p**2, axis=1)))),
        "position_rmse_axis_m": np.sqrt(np.mean(e_p**2, axis=0)).tolist(),
        "attitude_rmse_deg": float(np.degrees(np.sqrt(np.mean(np.sum(e_th**2, axis=1))))),
        "final_position_error_m": float(np.linalg.norm(e_p[-1])),
        "max_position_error_m": float(np.linalg.norm(e_p, axis=1).max()),
    }
    if P_pose is not None:
        e = np.concatenate([e_p, e_th], axis=1)
        nees = np.einsum("ni,ni->n", e, np.linalg.solve(P_pose, e[..., None])[..., 0])
        nees_p = np.einsum("ni,ni->n", e_p, np.linalg.solve(P_pose[:, :3, :3], e_p[..., None])[..., 0])
        out.update(nees=nees, mean_nees_6dof=float(nees.mean()), mean_nees_position=float(nees_p.mean()))
    return out


def dead_reckoning(
    imu: ImuData, t_imu: np.ndarray, p0, v0, q0, ba=None, bg=None
) -> tuple[np.ndarray, np.ndarray]:
    """IMU-only strapdown from the same start: (positions [N,3], quaternions [N,4]) at ``t_imu``."""
    s = integrate_strapdown(t_imu, imu.gyro, imu.accel, p0, v0, q0, bg, ba)
    return s.p, s.q


def bias_slices() -> tuple[slice, slice]:
    return BA_IDX, BG_IDX
