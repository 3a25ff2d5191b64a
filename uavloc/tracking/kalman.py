"""Constant-velocity Kalman filters on image boxes, vectorised over tracks.

Two state layouts, as in the reference trackers:

* :class:`KalmanFilterXYAH` (ByteTrack): ``(cx, cy, aspect, h, vcx, vcy, va, vh)``; noise scales with h.
* :class:`KalmanFilterXYWH` (BoT-SORT): ``(cx, cy, w, h, vcx, vcy, vw, vh)``; noise scales with w and h,
  which keeps the width estimate honest for tiny, nearly square targets.

Every method takes stacked ``(N, 8)`` means and ``(N, 8, 8)`` covariances, so one call predicts or
updates all tracks of a frame (no per-track Python loop in the hot path).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "KalmanFilterXYAH",
    "KalmanFilterXYWH",
    "xyxy_to_xyah",
    "xyah_to_xyxy",
    "xyxy_to_xywh",
    "xywh_to_xyxy",
]


def xyxy_to_xyah(b: np.ndarray) -> np.ndarray:
    """(x1, y1, x2, y2) -> (cx, cy, w/h, h)."""
    b = np.asarray(b, dtype=np.float64)
    w, h = b[..., 2] - b[..., 0], b[..., 3] - b[..., 1]
    return np.stack([b[..., 0] + w / 2, b[..., 1] + h / 2, w / np.maximum(h, 1e-9), h], -1)


def xyah_to_xyxy(s: np.ndarray) -> np.ndarray:
    """(cx, cy, w/h, h) -> (x1, y1, x2, y2)."""
    s = np.asarray(s, dtype=np.float64)
    w, h = s[..., 2] * s[..., 3], s[..., 3]
    return np.stack([s[..., 0] - w / 2, s[..., 1] - h / 2, s[..., 0] + w / 2, s[..., 1] + h / 2], -1)


def xyxy_to_xywh(b: np.ndarray) -> np.ndarray:
    """(x1, y1, x2, y2) -> (cx, cy, w, h)."""
    b = np.asarray(b, dtype=np.float64)
    w, h = b[..., 2] - b[..., 0], b[..., 3] - b[..., 1]
    return np.stack([b[..., 0] + w / 2, b[..., 1] + h / 2, w, h], -1)


def xywh_to_xyxy(s: np.ndarray) -> np.ndarray:
    """(cx, cy, w, h) -> (x1, y1, x2, y2)."""
    s = np.asarray(s, dtype=np.float64)
    return np.stack(
        [
            s[..., 0] - s[..., 2] / 2,
            s[..., 1] - s[..., 3] / 2,
            s[..., 0] + s[..., 2] / 2,
            s[..., 1] + s[..., 3] / 2,
        ],
        -1,
    )


class _ConstantVelocityKF:
    """Shared linear algebra; subclasses define the state-dependent noise scales."""

    ndim = 4

    def __init__(
        self,
        std_weight_position: float = 1.0 / 20,
        std_weight_velocity: float = 1.0 / 160,
        dt: float = 1.0,
        size_floor_px: float = 0.0,
    ):
        # Noise scales with the box size; ``size_floor_px`` keeps a 2-pixel target from getting a
        # sub-pixel motion model that no real detector jitter fits (0 = the reference behaviour).
        self.size_floor_px = float(size_floor_px)
        self.std_weight_position = float(std_weight_position)
        self.std_weight_velocity = float(std_weight_velocity)
        n = self.ndim
        self.F = np.eye(2 * n)
        self.F[:n, n:] = dt * np.eye(n)
        self.H = np.eye(n, 2 * n)

    def _f(self, size: np.ndarray) -> np.ndarray:
        return np.maximum(size, self.size_floor_px)

    # subclasses: (N, 4) measurement -> per-component std vectors
    def _init_std(self, z: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _process_std(self, mean: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _measure_std(self, mean: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def initiate(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tracks from measurements ``(N, 4)``: zero velocity, wide velocity prior."""
        z = np.atleast_2d(np.asarray(z, dtype=np.float64))
        mean = np.concatenate([z, np.zeros_like(z)], axis=1)
        std = self._init_std(z)
        return mean, _diag(std**2)

    def predict(self, mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One time step for all tracks: ``x <- F x``, ``P <- F P F^T + Q``."""
        if len(mean) == 0:
            return mean, cov
        Q = _diag(self._process_std(mean) ** 2)
        mean = mean @ self.F.T
        cov = self.F @ cov @ self.F.T + Q
        return mean, cov

    def project(self, mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measurement-space mean ``(N, 4)`` and covariance ``(N, 4, 4)``."""
        R = _diag(self._measure_std(mean) ** 2)
        return mean[:, : self.ndim], cov[:, : self.ndim, : self.ndim] + R

    def update(self, mean: np.ndarray, cov: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Correct every track with its measurement (rows of ``z``): ``K = P H^T S^-1`` by a batched solve."""
        if len(mean) == 0:
            return mean, cov
        z_mean, S = self.project(mean, cov)
        PHt = cov[:, :, : self.ndim]  # P H^T
        gain = np.linalg.solve(S, np.swapaxes(PHt, 1, 2))  # (N, 4, 8) = S^-1 H P
        gain = np.swapaxes(gain, 1, 2)  # K = P H^T S^-1, (N, 8, 4)
        innov = np.asarray(z, dtype=np.float64) - z_mean
        mean = mean + np.einsum("nij,nj->ni", gain, innov)
        cov = cov - gain @ S @ np.swapaxes(gain, 1, 2)
        return mean, cov

    def gating_distance(self, mean: np.ndarray, cov: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance ``(N_tracks, M)`` of measurements to each projected track."""
        z_mean, S = self.project(mean, cov)
        d = np.asarray(z, dtype=np.float64)[None, :, :] - z_mean[:, None, :]
        L = np.linalg.cholesky(S)
        sol = np.linalg.solve(L[:, None], d[..., None])[..., 0]
        return np.sum(sol**2, axis=-1)


def _diag(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape + (v.shape[-1],))
    idx = np.arange(v.shape[-1])
    out[..., idx, idx] = v
    return out


class KalmanFilterXYAH(_ConstantVelocityKF):
    """ByteTrack's filter: state ``(cx, cy, a, h)`` + velocities; aspect noise is a fixed small constant."""

    def _init_std(self, z: np.ndarray) -> np.ndarray:
        h, wp, wv = self._f(z[:, 3]), self.std_weight_position, self.std_weight_velocity
        c = np.ones_like(h)
        return np.stack(
            [2 * wp * h, 2 * wp * h, 1e-2 * c, 2 * wp * h, 10 * wv * h, 10 * wv * h, 1e-5 * c, 10 * wv * h], 1
        )

    def _process_std(self, mean: np.ndarray) -> np.ndarray:
        h, wp, wv = self._f(mean[:, 3]), self.std_weight_position, self.std_weight_velocity
        c = np.ones_like(h)
        return np.stack([wp * h, wp * h, 1e-2 * c, wp * h, wv * h, wv * h, 1e-5 * c, wv * h], 1)

    def _measure_std(self, mean: np.ndarray) -> np.ndarray:
        h, wp = self._f(mean[:, 3]), self.std_weight_position
        return np.stack([wp * h, wp * h, 1e-1 * np.ones_like(h), wp * h], 1)


class KalmanFilterXYWH(_ConstantVelocityKF):
    """BoT-SORT's filter: state ``(cx, cy, w, h)`` + velocities; noise proportional to w (x, w) and h (y, h)."""

    def _init_std(self, z: np.ndarray) -> np.ndarray:
        w, h, wp, wv = self._f(z[:, 2]), self._f(z[:, 3]), self.std_weight_position, self.std_weight_velocity
        return np.stack(
            [
                2 * wp * w,
                2 * wp * h,
                2 * wp * w,
                2 * wp * h,
                10 * wv * w,
                10 * wv * h,
                10 * wv * w,
                10 * wv * h,
            ],
            1,
        )

    def _process_std(self, mean: np.ndarray) -> np.ndarray:
        w, h, wp, wv = (
            self._f(mean[:, 2]),
            self._f(mean[:, 3]),
            self.std_weight_position,
            self.std_weight_velocity,
        )
        return np.stack([wp * w, wp * h, wp * w, wp * h, wv * w, wv * h, wv * w, wv * h], 1)

    def _measure_std(self, mean: np.ndarray) -> np.ndarray:
        w, h, wp = self._f(mean[:, 2]), self._f(mean[:, 3]), self.std_weight_position
        return np.stack([wp * w, wp * h, wp * w, wp * h], 1)
