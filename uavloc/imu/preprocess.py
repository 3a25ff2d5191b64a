"""IMU preprocessing: bias removal and the IMU (sensor) -> body mounting rotation.

The thesis (papers/002, Eq. 3.4-3.8) subtracts fixed biases and rotates the readings by a fixed
``R_ID``; its accelerometer "bias" also holds gravity. Here gravity is *not* part of the bias: it is
added back in the world frame by the integrator/EKF, which is right for any attitude. The thesis
mount is kept as :data:`THESIS_R_ID` for reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import matrix_to_quat, so3_log

from .euroc import ImuData, ImuSensorInfo

__all__ = ["ImuCalibration", "estimate_static_bias", "THESIS_R_ID"]

# papers/002 Eq. 3.4: IMU axes -> drone axes of the thesis platform (x<->y swapped, z flipped).
THESIS_R_ID = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
THESIS_R_ID.setflags(write=False)


@dataclass
class ImuCalibration:
    """Fixed IMU corrections: ``R_bs`` (sensor -> body rotation), lever arm ``t_bs`` (sensor origin in
    the body, m; kept for measurement models), constant ``gyro_bias``/``accel_bias`` in the sensor frame."""

    R_bs: np.ndarray = field(default_factory=lambda: np.eye(3))
    t_bs: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        self.R_bs = np.asarray(self.R_bs, dtype=np.float64)
        if self.R_bs.shape != (3, 3) or not np.allclose(self.R_bs @ self.R_bs.T, np.eye(3), atol=1e-6):
            raise InputError(f"R_bs must be a 3x3 rotation matrix, got {self.R_bs.tolist()}")
        if np.linalg.det(self.R_bs) < 0:
            raise InputError("R_bs has determinant -1 (a reflection); fix the mounting matrix's handedness")
        for name in ("t_bs", "gyro_bias", "accel_bias"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,):
                raise InputError(f"{name} must have 3 components, got shape {value.shape}")
            setattr(self, name, value)

    @classmethod
    def from_sensor_info(cls, info: ImuSensorInfo, **biases: np.ndarray) -> ImuCalibration:
        """From an EuRoC ``sensor.yaml``: ``T_BS`` gives the mount (sensor -> body)."""
        return cls(R_bs=info.T_BS[:3, :3], t_bs=info.T_BS[:3, 3], **biases)

    def apply(self, imu: ImuData) -> ImuData:
        """Readings with the biases removed, expressed in the body frame (vectorised)."""
        gyro = (imu.gyro - self.gyro_bias) @ self.R_bs.T
        accel = (imu.accel - self.accel_bias) @ self.R_bs.T
        return ImuData(imu.t_ns.copy(), gyro, accel)

    def to_dict(self) -> dict:
        return {
            "q_bs_wxyz": matrix_to_quat(self.R_bs).tolist(),
            "rotvec_bs": so3_log(self.R_bs).tolist(),
            "t_bs_m": self.t_bs.tolist(),
            "gyro_bias_rad_s": self.gyro_bias.tolist(),
            "accel_bias_m_s2": self.accel_bias.tolist(),
        }


def estimate_static_bias(
    imu: ImuData, duration_s: float = 1.0, gravity: float = 9.81, R_ws: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Biases from the first ``duration_s`` of a *still* IMU: ``(gyro_bias, accel_bias, R_ws)``.

    The gyro bias is the mean rate. A still accelerometer reads ``R_ws^T (0, 0, g)``; without a known
    attitude ``R_ws`` the tilt and the accelerometer bias cannot be told apart, so then the attitude is
    levelled from the mean reading (yaw 0) and the accelerometer bias returned is zero.
    """
    t = imu.seconds()
    still = t < duration_s
    if still.sum() < 10:
        raise InputError(f"duration_s={duration_s}: fewer than 10 IMU samples; use a longer still interval")
    gyro_bias = imu.gyro[still].mean(0)
    f = imu.accel[still].mean(0)
    up = np.array([0.0, 0.0, gravity])
    if R_ws is not None:
        R_ws = np.asarray(R_ws, dtype=np.float64)
        return gyro_bias, f - R_ws.T @ up, R_ws
    z_s = f / np.linalg.norm(f)  # world up in sensor coordinates
    x_s = np.cross([0.0, 1.0, 0.0], z_s) if abs(z_s[0]) > 0.9 else np.array([1.0, 0.0, 0.0]) - z_s[0] * z_s
    x_s /= np.linalg.norm(x_s)
    y_s = np.cross(z_s, x_s)
    R_sw = np.stack([x_s, y_s, z_s], axis=1)  # columns: world axes in the sensor frame
    return gyro_bias, np.zeros(3), R_sw.T
