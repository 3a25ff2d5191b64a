"""A PTZ camera simulator: commands arrive after a latency, pan/tilt move at a bounded slew rate, zoom at a
bounded rate inside its limits; :meth:`PTZCameraSim.sees` checks that the target's 3D box projects fully
inside the PTZ frame (the paper's success criterion).

The PTZ camera frame at pan ``a``, tilt ``e``: optical axis ``(cos e cos a, cos e sin a, sin e)`` in the
base frame; image x to the right, y down (OpenCV). Focal length is ``f0 * scale`` (``f0`` at zoom 1,
principal point at the image centre).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from uavloc.ptz.commands import PTZCommand, PTZMount

__all__ = ["PTZLimits", "PTZCameraSim", "success_rate"]


@dataclass(frozen=True)
class PTZLimits:
    latency_s: float = 0.05  # command to motion start (IP camera delay)
    pan_rate_rad_s: float = np.deg2rad(120.0)
    tilt_rate_rad_s: float = np.deg2rad(90.0)
    zoom_rate_per_s: float = 4.0  # scale units per second
    zoom_min: float = 1.0
    zoom_max: float = 30.0
    tilt_min_rad: float = np.deg2rad(-90.0)
    tilt_max_rad: float = np.deg2rad(90.0)


class PTZCameraSim:
    """Deterministic kinematic PTZ; call :meth:`command` when a command is sent, :meth:`advance` per tick."""

    def __init__(self, mount: PTZMount, width: int = 1920, height: int = 1080, f0_px: float = 1400.0,
                 limits: PTZLimits | None = None):  # fmt: skip
        self.mount, self.width, self.height, self.f0 = mount, int(width), int(height), float(f0_px)
        self.lim = limits or PTZLimits()
        self.pan = self.tilt = 0.0
        self.scale = self.lim.zoom_min
        self.time = 0.0
        self._pending: collections.deque[tuple[float, PTZCommand]] = collections.deque()
        self._target = (0.0, 0.0, self.scale)

    def command(self, cmd: PTZCommand, sent_at_s: float) -> None:
        """Queue a command; it takes effect ``latency_s`` after ``sent_at_s``."""
        self._pending.append((sent_at_s + self.lim.latency_s, cmd))

    def advance(self, t_s: float) -> None:
        """Move towards the latest effective command until time ``t_s`` (rate-limited)."""
        while self.time < t_s - 1e-12:
            nxt = self._pending[0][0] if self._pending else np.inf
            step_end = min(t_s, nxt) if nxt > self.time else self.time
            self._move(step_end - self.time)
            self.time = step_end
            while self._pending and self._pending[0][0] <= self.time + 1e-12:
                _, c = self._pending.popleft()
                self._target = (
                    c.pan_rad,
                    c.tilt_rad,
                    float(np.clip(c.zoom_scale, self.lim.zoom_min, self.lim.zoom_max)),
                )

    def _move(self, dt: float) -> None:
        if dt <= 0:
            return
        tp, tt, tz = self._target
        dp = (tp - self.pan + np.pi) % (2 * np.pi) - np.pi  # shortest way round
        self.pan += float(np.clip(dp, -self.lim.pan_rate_rad_s * dt, self.lim.pan_rate_rad_s * dt))
        tt = float(np.clip(tt, self.lim.tilt_min_rad, self.lim.tilt_max_rad))
        self.tilt += float(
            np.clip(tt - self.tilt, -self.lim.tilt_rate_rad_s * dt, self.lim.tilt_rate_rad_s * dt)
        )
        self.scale += float(
            np.clip(tz - self.scale, -self.lim.zoom_rate_per_s * dt, self.lim.zoom_rate_per_s * dt)
        )

    def R_cb(self) -> np.ndarray:
        """Base -> PTZ camera rotation at the current pan/tilt (rows: camera x, y, z axes in the base)."""
        a, e = self.pan, self.tilt
        z = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        x = np.array([np.sin(a), -np.cos(a), 0.0])  # right of the view, level
        y = np.cross(z, x)
        return np.stack([x, y, z])

    def project(self, X_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """PTZ pixels ``(N, 2)`` and depths of world points at the current state."""
        X = np.asarray(X_w, dtype=np.float64).reshape(-1, 3)
        Xc = ((X - self.mount.position) @ np.asarray(self.mount.R_bw).T) @ self.R_cb().T
        f = self.f0 * self.scale
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack(
                [f * Xc[:, 0] / z + (self.width - 1) / 2, f * Xc[:, 1] / z + (self.height - 1) / 2]
            )
        return uv, z

    def sees(self, corners_w: np.ndarray) -> bool:
        """True when every corner of the target's box is in front of and inside the PTZ frame."""
        uv, z = self.project(corners_w)
        inside = (
            (uv[:, 0] >= -0.5)
            & (uv[:, 0] <= self.width - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] <= self.height - 0.5)
        )
        return bool(np.all(z > 0) and np.all(inside))

    def target_fraction(self, corners_w: np.ndarray) -> float:
        """Width of the target's projected box as a fraction of the frame width (zoom quality)."""
        uv, _ = self.project(corners_w)
        return float((uv[:, 0].max() - uv[:, 0].min()) / self.width)


def success_rate(seen: np.ndarray) -> float:
    """Percentage of frames in which the target was completely inside the PTZ frame."""
    seen = np.asarray(seen, dtype=bool)
    return 100.0 * float(seen.mean()) if seen.size else 0.0
