"""IMU-rate prediction and late visual measurements: a time-ordered buffer with rollback and replay.

A visual measurement is made at its capture time but arrives later (segmentation, descriptors and
matching take tens of milliseconds). The buffer keeps, for each IMU sample of the last
``buffer_s`` seconds, the filter state at that sample, the reading (held until the next one) and the
measurements captured in that interval. A measurement older than the filter is inserted at its
capture time; the filter is restored to the state of that interval and every later IMU interval
and measurement is replayed, so the result equals an EKF that had the measurement on time (tested).
A measurement captured after the newest IMU sample is applied ahead of it and moved into its
interval when the next samples arrive (same result). Measurements older than the buffer are
dropped and counted.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from uavloc.errors import InputError

from .eskf import EkfState, ErrorStateEKF, UpdateResult

__all__ = ["PoseMeasurement", "PositionMeasurement", "LandmarkMeasurement", "DelayedFusion"]


@dataclass
class PoseMeasurement:
    """Body pose at capture time ``t`` (s): ``p`` [3], ``R_wb`` [3,3], ``cov`` 6x6 or 6 sigmas (p then theta)."""

    t: float
    p: np.ndarray
    R_wb: np.ndarray
    cov: np.ndarray
    result: UpdateResult | None = field(default=None, repr=False)

    def apply(self, ekf: ErrorStateEKF) -> UpdateResult:
        self.result = ekf.update_pose(self.p, self.R_wb, self.cov, kind="pose")
        return self.result


@dataclass
class PositionMeasurement:
    """World position of the body point ``lever_b`` at capture time ``t``; ``cov`` 3x3 or 3 sigmas."""

    t: float
    p: np.ndarray
    cov: np.ndarray
    lever_b: np.ndarray | None = None
    result: UpdateResult | None = field(default=None, repr=False)

    def apply(self, ekf: ErrorStateEKF) -> UpdateResult:
        self.result = ekf.update_position(self.p, self.cov, self.lever_b, kind="position")
        return self.result


@dataclass
class LandmarkMeasurement:
    """Matched map points ``points_w`` [M,3] seen at body offsets ``lever_b`` [M,3] at time ``t``."""

    t: float
    points_w: np.ndarray
    lever_b: np.ndarray
    sigma_m: float | np.ndarray
    # error-state components it may correct (None: all; ErrorStateEKF.update's ``states``)
    states: np.ndarray | None = None
    result: UpdateResult | None = field(default=None, repr=False)

    def apply(self, ekf: ErrorStateEKF) -> UpdateResult:
        self.result = ekf.update_points(
            self.points_w, self.lever_b, self.sigma_m, kind="landmarks", states=self.states
        )
        return self.result


@dataclass
class _Entry:
    t: float
    state: EkfState
    gyro: np.ndarray
    accel: np.ndarray
    measurements: list = field(default_factory=list)


class DelayedFusion:
    """Feeds an initialised :class:`ErrorStateEKF` with IMU samples and (possibly late) measurements."""

    def __init__(self, ekf: ErrorStateEKF, buffer_s: float = 1.0):
        if buffer_s <= 0:
            raise InputError(
                f"buffer_s={buffer_s}: must be > 0 (longer than the largest measurement latency)"
            )
        self.ekf = ekf
        self.buffer_s = float(buffer_s)
        self._entries: list[_Entry] = []
        self._times: list[float] = []
        self.dropped_late = 0
        self.replays = 0
        self.replayed_steps = 0

    @property
    def t(self) -> float:
        return self.ekf.t

    @property
    def oldest_time(self) -> float:
        """Capture time of the oldest measurement the buffer can still take (inf while empty)."""
        return self._times[0] if self._times else float("inf")

    def add_imu(self, t: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        """Propagate to ``t`` with the previous reading, then hold this one."""
        gyro = np.asarray(gyro, dtype=np.float64)
        accel = np.asarray(accel, dtype=np.float64)
        later: list = []
        if self._entries:
            last = self._entries[-1]
            if t <= last.t:
                raise InputError(f"IMU sample at {t:.6f} s is not after the previous one ({last.t:.6f} s)")
            if self.ekf.t > t:  # a measurement captured after this sample came first: redo the interval
                later = [m for m in last.measurements if m.t >= t]
                last.measurements = [m for m in last.measurements if m.t < t]
                self.ekf.restore(last.state)
                for m in last.measurements:
                    self.ekf.predict(last.gyro, last.accel, m.t - self.ekf.t)
                    m.apply(self.ekf)
                self.replays += 1
            self.ekf.predict(last.gyro, last.accel, t - self.ekf.t)
        elif t > self.ekf.t:  # first reading: cover the gap since initialisation with it
            self.ekf.predict(gyro, accel, t - self.ekf.t)
        self._entries.append(_Entry(float(t), self.ekf.snapshot(), gyro, accel, later))
        for m in later:  # they belong to the interval this sample starts
            self.ekf.predict(gyro, accel, m.t - self.ekf.t)
            m.apply(self.ekf)
        self._times.append(float(t))
        cut = bisect.bisect_left(self._times, t - self.buffer_s)
        if cut > 1:
            del self._entries[: cut - 1]
            del self._times[: cut - 1]

    def add_measurement(self, m: PoseMeasurement | PositionMeasurement) -> UpdateResult | None:
        """Apply ``m`` at its capture time ``m.t``; returns its result (None when older than the buffer)."""
        if not self._entries or m.t < self._times[0]:
            self.dropped_late += 1
            return None
        k = bisect.bisect_right(self._times, m.t) - 1
        entry = self._entries[k]
        times = [x.t for x in entry.measurements]
        entry.measurements.insert(bisect.bisect_right(times, m.t), m)
        if k == len(self._entries) - 1 and m.t >= self.ekf.t:
            self.ekf.predict(entry.gyro, entry.accel, m.t - self.ekf.t)
            return m.apply(self.ekf)
        self._replay(k)
        return m.result

    def state_at(self, t: float) -> EkfState:
        """The filter's prediction at ``t`` (inside the buffer, up to now), without changing the filter.

        Measurements captured in the same IMU interval before ``t`` are not applied to this copy (at
        200 Hz that interval is 5 ms).
        """
        if not self._entries or t < self._times[0]:
            raise InputError(
                f"t={t:.3f} s is outside the fusion buffer; raise buffer_s above the frame latency"
            )
        if t >= self.ekf.t:
            k, base = len(self._entries) - 1, self.ekf.snapshot()
        else:
            k = bisect.bisect_right(self._times, t) - 1
            base = self._entries[k].state
        entry = self._entries[k]
        now = self.ekf.snapshot()
        self.ekf.restore(base)
        self.ekf.predict(entry.gyro, entry.accel, t - self.ekf.t)
        out = self.ekf.snapshot()
        self.ekf.restore(now)
        return out

    def _replay(self, k: int) -> None:
        self.replays += 1
        self.ekf.restore(self._entries[k].state)
        for j in range(k, len(self._entries)):
            entry = self._entries[j]
            if j > k:
                prev = self._entries[j - 1]
                self.ekf.predict(prev.gyro, prev.accel, entry.t - self.ekf.t)
                entry.state = self.ekf.snapshot()
                self.replayed_steps += 1
            for m in entry.measurements:
                self.ekf.predict(entry.gyro, entry.accel, m.t - self.ekf.t)
                m.apply(self.ekf)
