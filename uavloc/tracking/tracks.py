"""Track state shared by ByteTrack and BoT-SORT, and the per-frame output record."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["TrackState", "Track", "TrackerOutput"]


class TrackState(enum.IntEnum):
    NEW = 0
    TRACKED = 1
    LOST = 2
    REMOVED = 3


class Track:
    """One target hypothesis: Kalman mean/covariance in the filter's layout, score, class, id, feature."""

    __slots__ = (
        "mean", "cov", "score", "cls", "track_id", "state", "is_activated", "frame_id",
        "start_frame", "tracklet_len", "feature", "det_index",
    )  # fmt: skip

    def __init__(self, mean: np.ndarray, cov: np.ndarray, score: float, cls: int, det_index: int):
        self.mean, self.cov = mean, cov
        self.score, self.cls, self.det_index = float(score), int(cls), int(det_index)
        self.track_id = 0
        self.state = TrackState.NEW
        self.is_activated = False
        self.frame_id = self.start_frame = 0
        self.tracklet_len = 0
        self.feature: np.ndarray | None = None

    @property
    def end_frame(self) -> int:
        return self.frame_id

    def update_feature(self, feature: np.ndarray | None, momentum: float) -> None:
        """Exponentially smoothed, L2-normalised appearance feature (BoT-SORT's EMA bank of one)."""
        if feature is None:
            return
        f = np.asarray(feature, dtype=np.float64)
        f = f / max(float(np.linalg.norm(f)), 1e-12)
        if self.feature is None:
            self.feature = f
        else:
            s = momentum * self.feature + (1.0 - momentum) * f
            self.feature = s / max(float(np.linalg.norm(s)), 1e-12)


@dataclass(frozen=True)
class TrackerOutput:
    """Confirmed tracks updated in this frame: ``boxes (N, 4)`` x1 y1 x2 y2, ids, scores, classes,
    and ``det_index`` (row of the input detection each track was matched to)."""

    boxes: np.ndarray
    ids: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    det_index: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @staticmethod
    def empty() -> TrackerOutput:
        return TrackerOutput(
            np.zeros((0, 4)), np.zeros(0, int), np.zeros(0), np.zeros(0, int), np.zeros(0, int)
        )
