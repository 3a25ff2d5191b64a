"""Tracker-side view of MOT CSV files: the reading/writing is ``uavloc.detect.mot`` (one format, one
implementation); this adds the frame-sorted, xyxy-box table the tracker loop and metrics index by frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from uavloc.detect.mot import MotWriter
from uavloc.detect.mot import read_mot as _read_mot_table
from uavloc.detect.types import Detections

__all__ = ["MotRows", "read_mot", "write_mot"]


@dataclass(frozen=True)
class MotRows:
    """Rows sorted by frame: ``frame (N,)``, ``ids (N,)``, ``boxes (N, 4)`` x1 y1 x2 y2, ``scores``, ``classes``."""

    frame: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    def at(self, f: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes, scores, classes of frame ``f`` (binary search on the sorted frame column)."""
        a, b = np.searchsorted(self.frame, f, "left"), np.searchsorted(self.frame, f, "right")
        return self.boxes[a:b], self.scores[a:b], self.classes[a:b]

    def as_mot6(self) -> np.ndarray:
        """``frame, id, x1, y1, x2, y2`` rows for :func:`uavloc.tracking.mot_metrics.mot_metrics`."""
        return np.column_stack([self.frame, self.ids, self.boxes])

    @staticmethod
    def empty() -> MotRows:
        return MotRows(
            np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0), np.zeros(0, int)
        )


def read_mot(path: str | os.PathLike) -> MotRows:
    """Read a MOT CSV through :func:`uavloc.detect.mot.read_mot` (its one-line errors included)."""
    t = _read_mot_table(path)
    order = np.argsort(t.frames, kind="stable")
    xywh = np.asarray(t.boxes_xywh, dtype=np.float64)[order]
    return MotRows(
        t.frames[order].astype(np.int64), t.ids[order].astype(np.int64),
        np.column_stack([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]]),
        np.asarray(t.scores, dtype=np.float64)[order], t.classes[order].astype(int),
    )  # fmt: skip


def write_mot(path: str | os.PathLike, rows: MotRows) -> None:
    """Write rows (with their ids) atomically through :class:`uavloc.detect.mot.MotWriter`."""
    with MotWriter(path) as w:
        for f in np.unique(rows.frame):
            b, s, c = rows.at(int(f))
            a = np.searchsorted(rows.frame, f, "left")
            w.write(int(f), Detections(b, s, c), track_ids=rows.ids[a : a + len(b)])
