"""A simulated indoor arena (papers/001 section 3.8): 8 m x 4 m floor, two fixed cameras with high
parallax, one PTZ, a drone the size of a DJI Spark on fixed (ellipse) or random (smoothed waypoint)
paths at 0.3-1 m/s, and a detector model with pixel noise, misses and false positives.

World frame: x along the 8 m side, y along the 4 m side, z up, origin at a floor corner. Everything
is seeded and deterministic; nothing here is rendered, the "images" are frame numbers and
:class:`ArenaDetector` returns the boxes a detector would (the pipeline accepts any ``detect(image)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.geometry import PinholeCamera
from uavloc.ptz.commands import PTZMount
from uavloc.stereo.rig import CalibratedCamera

__all__ = ["ArenaConfig", "Arena", "ArenaDetector", "look_at", "drone_corners"]

SPARK_SIZE_M = (0.289, 0.245, 0.056)


def look_at(position, target, camera: PinholeCamera, name: str = "cam") -> CalibratedCamera:
    """Camera at ``position`` looking at ``target`` in a z-up world, image y pointing down."""
    c = np.asarray(position, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ c
    return CalibratedCamera(camera, T, name)


def drone_corners(centre: np.ndarray, size_m=SPARK_SIZE_M) -> np.ndarray:
    """8 corners ``(N, 8, 3)`` of an axis-aligned drone box at ``centre (N, 3)``."""
    centre = np.atleast_2d(np.asarray(centre, dtype=np.float64))
    s = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)]) * np.asarray(
        size_m
    )
    return centre[:, None, :] + s[None]


@dataclass(frozen=True)
class ArenaConfig:
    length_m: float = 8.0
    width_m: float = 4.0
    fps: float = 15.0
    duration_s: float = 40.0
    path: str = "fixed"  # "fixed" (ellipse) or "random"
    speed_m_s: float = 0.5  # fixed path speed; random paths draw per-leg speeds in [0.3, 1.0]
    altitude_m: tuple[float, float] = (0.8, 2.0)
    image_size: tuple[int, int] = (1280, 720)
    focal_px: float = 900.0
    dist: tuple[float, ...] = (-0.05, 0.01, 0.0, 0.0, 0.0)
    pixel_sigma: float = 1.0  # detector box-centre jitter, px
    miss_rate: float = 0.05  # base per-camera miss probability
    miss_per_px: float = 0.0  # extra miss probability per pixel the box is below 15 px wide
    fp_rate: float = 0.02  # false positives per camera per frame
    seed: int = 0


class Arena:
    """Cameras, PTZ mount and the drone trajectory of one seeded run."""

    def __init__(self, cfg: ArenaConfig | None = None):
        self.cfg = c = cfg or ArenaConfig()
        W, H = c.image_size
        intr = PinholeCamera(W, H, c.focal_px, c.focal_px, (W - 1) / 2, (H - 1) / 2, c.dist)
        centre = np.array([c.length_m / 2, c.width_m / 2, 1.2])
        self.cameras = [
            look_at([-0.3, -0.6, 2.4], centre, intr, "cam1"),
            look_at([c.length_m + 0.3, -0.6, 2.4], centre, intr, "cam2"),
        ]
        self.mount = PTZMount.facing([c.length_m / 2, c.width_m + 1.5, 1.5], -np.pi / 2)
        self.rng = np.random.default_rng(c.seed)
        self.times = np.arange(0.0, c.duration_s, 1.0 / c.fps)
        self.positions = self._trajectory()

    def _trajectory(self) -> np.ndarray:
        c, t = self.cfg, self.times
        if c.path == "fixed":
            a, b = 0.35 * c.length_m, 0.3 * c.width_m
            perim = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))  # Ramanujan
            phase = 2 * np.pi * c.speed_m_s * t / perim
            z = np.mean(c.altitude_m) + 0.25 * np.sin(2 * phase)
            return np.column_stack([c.length_m / 2 + a * np.cos(phase), c.width_m / 2 + b * np.sin(phase), z])
        if c.path != "random":
            raise ValueError(f"arena path={c.path!r}: use 'fixed' or 'random'")
        lo = np.array([0.8, 0.6, c.altitude_m[0]])
        hi = np.array([c.length_m - 0.8, c.width_m - 0.6, c.altitude_m[1]])
        pts, times = [self.rng.uniform(lo, hi)], [0.0]
        while times[-1] < t[-1]:
            p = self.rng.uniform(lo, hi)
            v = self.rng.uniform(0.3, 1.0)
            times.append(times[-1] + np.linalg.norm(p - pts[-1]) / v)
            pts.append(p)
        pts, times = np.array(pts), np.array(times)
        return np.column_stack([np.interp(t, times, pts[:, k]) for k in range(3)])

    def boxes(self, k: int) -> list[tuple[np.ndarray, bool]]:
        """True box ``x1 y1 x2 y2`` of the drone in each camera at frame ``k`` and whether it is in view."""
        corners = drone_corners(self.positions[k])[0]
        out = []
        for cam in self.cameras:
            uv, z = cam.project(corners)
            b = np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()]) + 0.5
            W, H = cam.camera.width, cam.camera.height
            vis = bool(np.all(z > 0) and b[0] >= 0 and b[1] >= 0 and b[2] <= W and b[3] <= H)
            out.append((b, vis))
        return out


class ArenaDetector:
    """``detect(frame_number) -> (boxes, scores, classes)`` for camera ``index`` of an :class:`Arena`."""

    def __init__(self, arena: Arena, index: int, seed: int = 0):
        self.arena, self.index = arena, index
        self.rng = np.random.default_rng([seed, index])

    def detect(self, image) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, k = self.arena.cfg, int(image)
        box, vis = self.arena.boxes(k)[self.index]
        boxes, scores = [], []
        w = box[2] - box[0]
        p_miss = c.miss_rate + c.miss_per_px * max(0.0, 15.0 - w)
        if vis and self.rng.random() >= p_miss:
            jitter = self.rng.normal(0, c.pixel_sigma, 2)
            boxes.append(box + np.concatenate([jitter, jitter]))
            scores.append(float(np.clip(self.rng.normal(0.75, 0.1), 0.3, 0.99)))
        W, H = c.image_size
        for _ in range(self.rng.poisson(c.fp_rate)):
            xy = self.rng.uniform([0, 0], [W - 30, H - 30])
            boxes.append(np.concatenate([xy, xy + self.rng.uniform(8, 30, 2)]))
            scores.append(float(self.rng.uniform(0.25, 0.5)))
        if not boxes:
            return np.zeros((0, 4)), np.zeros(0), np.zeros(0, int)
        return np.array(boxes), np.array(scores), np.zeros(len(boxes), int)
