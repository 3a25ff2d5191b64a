"""EuRoC ASL CSV readers and writers: ``imu0/data.csv``, ground truth, ``sensor.yaml``.

Layout (one header line starting with ``#``, comma separated, timestamps in integer nanoseconds):

* IMU: ``timestamp, w_x, w_y, w_z [rad/s], a_x, a_y, a_z [m/s^2]`` in the sensor frame S;
* ground truth (``state_groundtruth_estimate0/data.csv``, or ``gt0/data.csv`` in the shared sample):
  ``timestamp, p_RS_R (3) [m], q_RS (w, x, y, z), v_RS_R (3) [m/s], b_w (3) [rad/s], b_a (3) [m/s^2]``;
  the last 9 columns are optional (motion-capture files have only position and quaternion).

EuRoC quaternions are already w-first Hamilton; they are normalised and stored with ``w >= 0`` as
DESIGN.md asks. ``q_RS`` maps sensor (body) coordinates into the world R (gravity along -z).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import quat_canonical
from uavloc.io_atomic import atomic_text_file

__all__ = [
    "ImuData",
    "GroundTruth",
    "ImuSensorInfo",
    "read_euroc_imu",
    "read_euroc_groundtruth",
    "read_imu_sensor_yaml",
    "write_euroc_imu",
    "write_euroc_groundtruth",
]

IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)
GT_HEADER = (
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
    "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
    "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]"
)


@dataclass
class ImuData:
    """IMU samples: ``t_ns`` [N] int64, ``gyro`` [N,3] rad/s, ``accel`` [N,3] m/s^2 (specific force)."""

    t_ns: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        self.gyro = np.asarray(self.gyro, dtype=np.float64).reshape(-1, 3)
        self.accel = np.asarray(self.accel, dtype=np.float64).reshape(-1, 3)
        n = len(self.t_ns)
        if self.gyro.shape != (n, 3) or self.accel.shape != (n, 3):
            raise DataError(
                f"IMU arrays disagree: {n} timestamps, gyro {self.gyro.shape}, accel {self.accel.shape}"
            )
        if n > 1 and np.any(np.diff(self.t_ns) <= 0):
            raise DataError("IMU timestamps must increase strictly; sort the file and drop duplicate rows")

    def __len__(self) -> int:
        return len(self.t_ns)

    def seconds(self, t0_ns: int | None = None) -> np.ndarray:
        """Timestamps in seconds since ``t0_ns`` (default: the first sample), float64."""
        t0 = int(self.t_ns[0]) if t0_ns is None else int(t0_ns)
        return (self.t_ns - t0) * 1e-9

    def slice_time(self, start_ns: int, stop_ns: int) -> ImuData:
        """Samples with ``start_ns <= t < stop_ns``."""
        keep = (self.t_ns >= start_ns) & (self.t_ns < stop_ns)
        return ImuData(self.t_ns[keep], self.gyro[keep], self.accel[keep])

    @property
    def rate_hz(self) -> float:
        return float(1e9 / np.median(np.diff(self.t_ns))) if len(self) > 1 else float("nan")


@dataclass
class GroundTruth:
    """Ground-truth states: position ``p`` [N,3] m and ``q`` [N,4] (w,x,y,z, body -> world), optional
    velocity ``v`` [N,3] and biases ``bg``/``ba`` [N,3] (NaN where the file has none)."""

    t_ns: np.ndarray
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray = field(default=None)  # type: ignore[assignment]
    bg: np.ndarray = field(default=None)  # type: ignore[assignment]
    ba: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        n = len(self.t_ns)
        self.p = np.asarray(self.p, dtype=np.float64).reshape(n, 3)
        self.q = quat_canonical(np.asarray(self.q, dtype=np.float64).reshape(n, 4))
        for name in ("v", "bg", "ba"):
            value = getattr(self, name)
            setattr(
                self,
                name,
                np.full((n, 3), np.nan) if value is None else np.asarray(value, float).reshape(n, 3),
            )
        if n > 1 and np.any(np.diff(self.t_ns) <= 0):
            raise DataError("ground-truth timestamps must increase strictly; sort the file")

    def __len__(self) -> int:
        return len(self.t_ns)

    def seconds(self, t0_ns: int | None = None) -> np.ndarray:
        t0 = int(self.t_ns[0]) if t0_ns is None else int(t0_ns)
        return (self.t_ns - t0) * 1e-9


@dataclass(frozen=True)
class ImuSensorInfo:
    """What ``imu0/sensor.yaml`` says: ``T_BS`` (sensor -> body), rate and the four noise densities."""

    T_BS: np.ndarray
    rate_hz: float
    gyro_noise_density: float  # rad/s/sqrt(Hz)
    gyro_random_walk: float  # rad/s^2/sqrt(Hz)
    accel_noise_density: float  # m/s^2/sqrt(Hz)
    accel_random_walk: float  # m/s^3/sqrt(Hz)


def _load_csv(path: Path, min_cols: int, what: str) -> np.ndarray:
    if not path.is_file():
        raise DataError(f"{path}: no such {what} file; pass the EuRoC CSV (e.g. mav0/imu0/data.csv)")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{path}: no rows; the {what} file is empty")
    try:
        # timestamps need int64 (ns): read the columns as text, convert apart
        raw = np.loadtxt(lines, delimiter=",", dtype=str, ndmin=2)
    except ValueError as exc:
        raise DataError(f"{path}: not a comma-separated EuRoC {what} file ({exc})") from None
    if raw.shape[1] < min_cols:
        raise DataError(f"{path}: {raw.shape[1]} columns, an EuRoC {what} file needs at least {min_cols}")
    return raw


def _parse(raw: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        t_ns = raw[:, 0].astype(np.int64)
        values = raw[:, 1:].astype(np.float64)
    except ValueError as exc:
        raise DataError(f"{path}: non-numeric value ({exc}); fix or remove that row") from None
    if not np.all(np.isfinite(values)):
        raise DataError(f"{path}: NaN or inf values; fix or remove those rows")
    return t_ns, values


def read_euroc_imu(path: str | os.PathLike) -> ImuData:
    """Read ``imu0/data.csv`` (or the folder ``imu0`` / ``mav0`` containing it)."""
    path = Path(path)
    if path.is_dir():
        path = next(
            (c for c in (path / "data.csv", path / "imu0" / "data.csv") if c.is_file()), path / "data.csv"
        )
    t_ns, v = _parse(_load_csv(path, 7, "IMU"), path)
    return ImuData(t_ns, v[:, 0:3], v[:, 3:6])


def read_euroc_groundtruth(path: str | os.PathLike) -> GroundTruth:
    """Read a ground-truth CSV (``state_groundtruth_estimate0``/``gt0`` ``data.csv``, or the ``mav0`` folder)."""
    path = Path(path)
    if path.is_dir():
        names = ("data.csv", "state_groundtruth_estimate0/data.csv", "gt0/data.csv")
        path = next((path / c for c in names if (path / c).is_file()), path / "data.csv")
    t_ns, v = _parse(_load_csv(path, 8, "ground-truth"), path)
    full = v.shape[1] >= 16
    return GroundTruth(
        t_ns, v[:, 0:3], v[:, 3:7],
        v[:, 7:10] if full else None, v[:, 10:13] if full else None, v[:, 13:16] if full else None,
    )  # fmt: skip


def _yaml_number(text: str, key: str, path: Path) -> float:
    m = re.search(rf"^\s*{key}\s*:\s*([-+0-9.eE]+)", text, re.MULTILINE)
    if not m:
        raise DataError(f"{path}: no '{key}' entry; an EuRoC imu sensor.yaml has it")
    try:
        return float(m.group(1))
    except ValueError:
        raise DataError(f"{path}: '{key}: {m.group(1)}' is not a number; fix the sensor.yaml") from None


def read_imu_sensor_yaml(path: str | os.PathLike) -> ImuSensorInfo:
    """Read an EuRoC ``imu0/sensor.yaml`` (its ``%YAML:1.0`` OpenCV header defeats PyYAML, so it is parsed here)."""
    path = Path(path)
    if path.is_dir():
        path = path / "sensor.yaml"
    if not path.is_file():
        raise DataError(f"{path}: no such sensor.yaml; pass the imu0 folder of an EuRoC sequence")
    text = path.read_text()
    m = re.search(r"T_BS:.*?data:\s*\[([^\]]*)\]", text, re.DOTALL)
    T = np.eye(4)
    if m:
        try:
            values = np.array([float(x) for x in m.group(1).replace("\n", " ").split(",") if x.strip()])
        except ValueError as exc:
            raise DataError(f"{path}: T_BS has a non-numeric value ({exc}); fix the sensor.yaml") from None
        if values.size != 16 or not np.all(np.isfinite(values)):
            raise DataError(f"{path}: T_BS has {values.size} values, expected 16 finite numbers")
        T = values.reshape(4, 4)
    return ImuSensorInfo(
        T_BS=T,
        rate_hz=_yaml_number(text, "rate_hz", path),
        gyro_noise_density=_yaml_number(text, "gyroscope_noise_density", path),
        gyro_random_walk=_yaml_number(text, "gyroscope_random_walk", path),
        accel_noise_density=_yaml_number(text, "accelerometer_noise_density", path),
        accel_random_walk=_yaml_number(text, "accelerometer_random_walk", path),
    )


def write_euroc_imu(path: str | os.PathLike, imu: ImuData) -> Path:
    """Write ``imu`` as an EuRoC ``data.csv`` (atomic)."""
    path = Path(path)
    with atomic_text_file(path) as handle:
        handle.write(IMU_HEADER + "\n")
        body = np.column_stack([imu.gyro, imu.accel])
        for t, row in zip(imu.t_ns, body):
            handle.write(f"{int(t)}," + ",".join(f"{x:.10g}" for x in row) + "\n")
    return path


def write_euroc_groundtruth(path: str | os.PathLike, gt: GroundTruth) -> Path:
    """Write ``gt`` as an EuRoC ground-truth ``data.csv`` (all 17 columns; NaN biases written as 0)."""
    path = Path(path)
    cols = np.column_stack([gt.p, gt.q, np.nan_to_num(gt.v), np.nan_to_num(gt.bg), np.nan_to_num(gt.ba)])
    with atomic_text_file(path) as handle:
        handle.write(GT_HEADER + "\n")
        for t, row in zip(gt.t_ns, cols):
            handle.write(f"{int(t)}," + ",".join(f"{x:.10g}" for x in row) + "\n")
    return path
