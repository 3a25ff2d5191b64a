"""Synthetic IMU from any trajectory: white noise, bias random walk, gravity, at a chosen rate (200 Hz).

The clean readings are made *consistent with the strapdown integrator* (:mod:`uavloc.imu.strapdown`):
over each interval ``[t_k, t_k+1)`` the gyro reads ``Log(R_k^T R_k+1) / dt`` and the accelerometer
``R_k^T ((v_k+1 - v_k) / dt - g_w)``, the interval means a zero-order-hold integrator needs. So noise-
free readings dead-reckon back onto the trajectory (to the trapezoid error of the position, ~1e-6 m
over a minute); every error the tests or benchmarks see then comes from the noise model alone.

Noise (continuous densities, as in EuRoC's ``sensor.yaml`` and Kalibr): the discrete white noise
has sigma ``density / sqrt(dt)``; the bias is a random walk ``b_k+1 = b_k + rw * sqrt(dt) * N(0, I)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from uavloc.errors import InputError
from uavloc.geometry import attitude_to_R_enu_body, matrix_to_quat, quat_to_matrix, so3_log

from .euroc import GroundTruth, ImuData
from .strapdown import GRAVITY_W

__all__ = ["ImuNoise", "Trajectory", "synthesize_imu", "figure_eight_flight", "EUROC_ADIS16448"]


@dataclass(frozen=True)
class ImuNoise:
    """Densities (rad/s/sqrt(Hz), rad/s^2/sqrt(Hz), m/s^2/sqrt(Hz), m/s^3/sqrt(Hz)) and initial biases."""

    gyro_noise_density: float = 1.6968e-4
    gyro_random_walk: float = 1.9393e-5
    accel_noise_density: float = 2.0e-3
    accel_random_walk: float = 3.0e-3
    gyro_bias0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def zero(cls) -> ImuNoise:
        return cls(0.0, 0.0, 0.0, 0.0)


# The EuRoC MAV's ADIS16448 (imu0/sensor.yaml), the noise the thesis's class of IMU has.
EUROC_ADIS16448 = ImuNoise()


@dataclass
class Trajectory:
    """Body poses over time: ``t`` [N] s, ``p`` [N,3] m, ``q`` [N,4] body -> world (w-first), and
    optionally ``v`` [N,3] m/s (else it is the derivative of a cubic spline through ``p``)."""

    t: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64)
        n = len(self.t)
        self.p = np.asarray(self.p, dtype=np.float64).reshape(n, 3)
        self.q = np.asarray(self.q, dtype=np.float64).reshape(n, 4)
        if self.v is not None:
            self.v = np.asarray(self.v, dtype=np.float64).reshape(n, 3)
        if n < 1 or np.any(np.diff(self.t) <= 0):
            raise InputError("a trajectory needs poses with strictly increasing times")

    @classmethod
    def from_groundtruth(cls, gt: GroundTruth, t0_ns: int | None = None) -> Trajectory:
        v = gt.v if np.all(np.isfinite(gt.v)) else None
        return cls(gt.seconds(t0_ns), gt.p, gt.q, v)

    def resample(self, t: np.ndarray) -> Trajectory:
        """The trajectory at times ``t`` (cubic spline in position, C2 rotation spline in attitude)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if len(self.t) < 4:
            raise InputError(f"resampling needs >= 4 trajectory poses, got {len(self.t)}")
        if t.min() < self.t[0] - 1e-9 or t.max() > self.t[-1] + 1e-9:
            raise InputError(
                f"times [{t[0]:.3f}, {t[-1]:.3f}] s leave the trajectory [{self.t[0]:.3f}, {self.t[-1]:.3f}] s"
            )
        t = np.clip(t, self.t[0], self.t[-1])
        spline = CubicSpline(self.t, self.p, axis=0)
        rot = RotationSpline(self.t, Rotation.from_quat(self.q[:, [1, 2, 3, 0]]))
        q = rot(t).as_quat()[:, [3, 0, 1, 2]]
        return Trajectory(t, spline(t), q, spline(t, 1))


def synthesize_imu(
    trajectory: Trajectory,
    rate_hz: float = 200.0,
    noise: ImuNoise = EUROC_ADIS16448,
    gravity_w: np.ndarray = GRAVITY_W,
    seed: int = 0,
    t0_ns: int = 0,
) -> tuple[ImuData, Trajectory, dict[str, np.ndarray]]:
    """Body-frame IMU readings along ``trajectory`` at ``rate_hz``.

    Returns ``(imu, truth, biases)``: ``truth`` is the trajectory at the IMU times (what the readings
    integrate to), ``biases`` holds the true ``gyro``/``accel`` bias [N,3] of every sample. Readings
    are ``clean + bias + white``; ``imu.t_ns = t0_ns + round(t * 1e9)``.
    """
    if rate_hz <= 0:
        raise InputError(f"rate_hz={rate_hz}: must be > 0 (200 for the thesis's IMU)")
    dt = 1.0 / rate_hz
    n = int(np.floor((trajectory.t[-1] - trajectory.t[0]) / dt + 1e-9)) + 1
    t = trajectory.t[0] + dt * np.arange(n)
    truth = trajectory.resample(t)
    if trajectory.v is not None and len(trajectory.t) == n and np.allclose(trajectory.t, t):
        truth.v = trajectory.v
    R = quat_to_matrix(truth.q)
    gyro = np.empty((n, 3))
    accel = np.empty((n, 3))
    gyro[:-1] = so3_log(np.swapaxes(R[:-1], 1, 2) @ R[1:]) / dt
    a_w = np.diff(truth.v, axis=0) / dt
    accel[:-1] = np.einsum("kji,kj->ki", R[:-1], a_w - np.asarray(gravity_w))
    gyro[-1], accel[-1] = gyro[-2], accel[-2]
    # velocity consistent with the integrator: v_k+1 = v_k + a_k dt holds by construction
    rng = np.random.default_rng(seed)
    sq = np.sqrt(dt)
    bg = np.asarray(noise.gyro_bias0) + np.cumsum(
        np.vstack([np.zeros((1, 3)), noise.gyro_random_walk * sq * rng.standard_normal((n - 1, 3))]), axis=0
    )
    ba = np.asarray(noise.accel_bias0) + np.cumsum(
        np.vstack([np.zeros((1, 3)), noise.accel_random_walk * sq * rng.standard_normal((n - 1, 3))]), axis=0
    )
    gyro_m = gyro + bg + noise.gyro_noise_density / sq * rng.standard_normal((n, 3))
    accel_m = accel + ba + noise.accel_noise_density / sq * rng.standard_normal((n, 3))
    t_ns = int(t0_ns) + np.round((t - t[0]) * 1e9).astype(np.int64)
    return ImuData(t_ns, gyro_m, accel_m), truth, {"gyro": bg, "accel": ba}


def figure_eight_flight(
    duration_s: float = 40.0,
    rate_hz: float = 200.0,
    centre: tuple[float, float, float] = (0.0, 0.0, 1.5),
    extent_m: tuple[float, float] = (3.5, 2.0),
    period_s: float = 20.0,
    height_amp_m: float = 0.3,
    tilt_deg: float = 5.0,
) -> Trajectory:
    """An indoor flight (thesis arena scale, 10 m x 10 m): a figure eight in x-y, a slow height wave,
    heading along the velocity (FRD body, ENU world) and a few degrees of roll/pitch wobble."""
    t = np.arange(int(round(duration_s * rate_hz)) + 1) / rate_hz
    w = 2 * np.pi / period_s
    ax, ay = extent_m
    p = np.stack(
        [
            centre[0] + ax * np.sin(w * t),
            centre[1] + ay * np.sin(2 * w * t),
            centre[2] + height_amp_m * np.sin(0.5 * w * t),
        ],
        axis=1,
    )
    v = np.stack(
        [
            ax * w * np.cos(w * t),
            2 * ay * w * np.cos(2 * w * t),
            0.5 * height_amp_m * w * np.cos(0.5 * w * t),
        ],
        1,
    )
    yaw = np.unwrap(np.arctan2(v[:, 0], v[:, 1]))  # heading from north (y) towards east (x)
    tilt = np.radians(tilt_deg)
    R = attitude_to_R_enu_body(yaw, tilt * np.sin(1.3 * w * t), tilt * np.sin(1.7 * w * t + 0.5))
    return Trajectory(t, p, matrix_to_quat(R), v)
