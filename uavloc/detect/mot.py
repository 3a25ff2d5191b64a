"""MOT-format CSV of per-frame detections or tracks (MOTChallenge MOT17 layout, 9 columns, no header).

``frame,id,bb_left,bb_top,bb_width,bb_height,conf,class,visibility``: frames are 1-based as in
MOTChallenge; ``id`` is -1 for untracked detections; ``class`` is the model's 0-based class index
(MOT17's own pedestrian classes do not apply); ``visibility`` is -1 (unknown). Boxes are pixels in
the continuous box convention of :mod:`uavloc.detect.types`. The reader also accepts the 10-column
MOTChallenge ``det.txt`` (x, y, z world columns, class taken as -1) and 6-8 column files.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.detect.types import Detections
from uavloc.errors import DataError
from uavloc.io_atomic import atomic_text_file

MOT_COLUMNS = ("frame", "id", "bb_left", "bb_top", "bb_width", "bb_height", "conf", "class", "visibility")


def mot_rows(frame: int, detections: Detections, track_ids: np.ndarray | None = None) -> np.ndarray:
    """[N,9] float64 MOT rows of one frame (``frame`` is written as given: pass the 1-based number)."""
    n = len(detections)
    ids = np.full(n, -1.0) if track_ids is None else np.asarray(track_ids, dtype=np.float64).reshape(n)
    return np.column_stack(
        [
            np.full(n, float(frame)),
            ids,
            detections.boxes_xywh.astype(np.float64),
            detections.scores.astype(np.float64),
            detections.classes.astype(np.float64),
            np.full(n, -1.0),
        ]
    ).reshape(n, 9)


def format_rows(rows: np.ndarray) -> str:
    """Text of MOT rows: integer frame/id/class/visibility, boxes to 0.01 px, scores to 1e-4."""
    lines = [
        f"{int(r[0])},{int(r[1])},{r[2]:.2f},{r[3]:.2f},{r[4]:.2f},{r[5]:.2f},{r[6]:.4f},{int(r[7])},{int(r[8])}"
        for r in rows
    ]
    return "".join(line + "\n" for line in lines)


class MotWriter:
    """Streams MOT rows to a temporary file and renames it over ``path`` on ``close`` (atomic)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._context = atomic_text_file(self.path)
        self._handle = self._context.__enter__()
        self.rows_written = 0

    def write(self, frame: int, detections: Detections, track_ids: np.ndarray | None = None) -> None:
        rows = mot_rows(frame, detections, track_ids)
        self._handle.write(format_rows(rows))
        self.rows_written += len(rows)

    def close(self) -> None:
        if self._context is not None:
            self._context.__exit__(None, None, None)
            self._context = None

    def abort(self) -> None:
        """Drop the partial file (called on errors)."""
        if self._context is not None:
            try:
                self._context.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except RuntimeError:
                pass
            self._context = None

    def __enter__(self) -> MotWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_mot(path: str | os.PathLike, frames: Iterable[tuple[int, Detections]]) -> Path:
    """Write ``(frame_number, detections)`` pairs as one MOT file atomically."""
    with MotWriter(path) as writer:
        for frame, detections in frames:
            writer.write(frame, detections)
    return Path(path)


@dataclass
class MotTable:
    """A MOT file as columns: ``frames`` [N] int, ``ids`` [N] int, ``boxes_xywh`` [N,4], ``scores``, ``classes``."""

    frames: np.ndarray
    ids: np.ndarray
    boxes_xywh: np.ndarray
    scores: np.ndarray
    classes: np.ndarray

    def __len__(self) -> int:
        return len(self.frames)

    def frame(self, number: int, class_names: tuple[str, ...] = ()) -> Detections:
        """The detections of one frame (by its number in the file)."""
        m = self.frames == number
        xywh = self.boxes_xywh[m]
        return Detections(
            np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], 1),
            self.scores[m],
            self.classes[m],
            class_names,
        )

    def by_frame(self) -> dict[int, Detections]:
        return {int(f): self.frame(int(f)) for f in np.unique(self.frames)}


def read_mot(path: str | os.PathLike) -> MotTable:
    """Read a MOT CSV (6 to 10 columns); an empty file gives an empty table."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such MOT file; write one with `uavloc detect --out {path}`")
    text = path.read_text()
    if not text.strip():
        z = np.zeros(0)
        return MotTable(z.astype(np.int64), z.astype(np.int64), np.zeros((0, 4)), z, z.astype(np.int64))
    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise DataError(f"{path}: not a MOT CSV ({exc}); expected rows frame,id,x,y,w,h,conf,...") from exc
    if data.shape[1] < 6 or data.shape[1] > 10:
        raise DataError(f"{path}: MOT rows need 6 to 10 comma-separated columns, got {data.shape[1]}")
    n = len(data)
    scores = data[:, 6] if data.shape[1] > 6 else np.ones(n)
    classes = data[:, 7] if data.shape[1] in (8, 9) else np.full(n, -1.0)
    return MotTable(
        data[:, 0].astype(np.int64),
        data[:, 1].astype(np.int64),
        data[:, 2:6].copy(),
        scores.astype(np.float32),
        classes.astype(np.int64),
    )
