"""IMU data in the runtime: EuRoC ASL readers/writers, bias and mounting correction, strapdown
integration and a synthetic IMU generator (numpy only)."""

from .euroc import (
    GroundTruth,
    ImuData,
    ImuSensorInfo,
    read_euroc_groundtruth,
    read_euroc_imu,
    read_imu_sensor_yaml,
)
from .preprocess import ImuCalibration, estimate_static_bias
from .strapdown import GRAVITY_W, StrapdownState, integrate_strapdown
from .synthetic import ImuNoise, Trajectory, synthesize_imu

__all__ = [
    "ImuData",
    "GroundTruth",
    "ImuSensorInfo",
    "read_euroc_imu",
    "read_euroc_groundtruth",
    "read_imu_sensor_yaml",
    "ImuCalibration",
    "estimate_static_bias",
    "GRAVITY_W",
    "StrapdownState",
    "integrate_strapdown",
    "ImuNoise",
    "Trajectory",
    "synthesize_imu",
]
