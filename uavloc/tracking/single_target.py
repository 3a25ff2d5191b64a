"""The paper's single-target tracking metrics (papers/001 section 3.4): NOT, TL, ATL, MR, LTMR.

Inputs are per-frame outputs only (the clip is known to hold one target from start to finish):

* a *trajectory* is a maximal run of consecutive frames in which the same track id is output;
* **NOT** (number of tracks): distinct track ids output over the clip (ids, not the id counter: ids
  consumed by discarded tentative tracks never appear);
* **TL** (tracking length): frames of the longest trajectory;
* **ATL** (average tracking length): mean frames per trajectory;
* **MR** (matching rate, %): frames in which the target is assigned an id / frames in which the
  target is detected (a frame with at least one detection);
* **LTMR** (long-term matching rate, %): frames belonging to trajectories longer than
  ``long_track_frames`` / frames in which the target is detected.

:func:`pool_single_target` aggregates clips the way Table 2 reports a tracker: NOT summed, TL the
longest over all clips, ATL over all trajectories, MR/LTMR over all frames.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["SingleTargetResult", "trajectories", "single_target_metrics", "pool_single_target"]


@dataclass(frozen=True)
class SingleTargetResult:
    NOT: int
    TL: int
    ATL: float
    MR: float  # percent
    LTMR: float  # percent
    trajectory_lengths: tuple[int, ...]
    detected_frames: int
    matched_frames: int
    long_frames: int

    def row(self) -> dict:
        d = asdict(self)
        d.pop("trajectory_lengths")
        return d


def trajectories(frames: np.ndarray, ids: np.ndarray) -> list[tuple[int, int, int]]:
    """``(track_id, first_frame, length)`` of every maximal consecutive-frame run of one id."""
    frames = np.asarray(frames, dtype=np.int64)
    ids = np.asarray(ids, dtype=np.int64)
    if len(frames) == 0:
        return []
    # unique (id, frame) pairs sorted by id then frame; a run breaks where the id changes or frames jump
    pairs = np.unique(np.stack([ids, frames], 1), axis=0)
    new_run = np.ones(len(pairs), bool)
    new_run[1:] = (pairs[1:, 0] != pairs[:-1, 0]) | (pairs[1:, 1] != pairs[:-1, 1] + 1)
    starts = np.flatnonzero(new_run)
    lengths = np.diff(np.append(starts, len(pairs)))
    return [(int(pairs[s, 0]), int(pairs[s, 1]), int(n)) for s, n in zip(starts, lengths)]


def single_target_metrics(
    track_frames: np.ndarray,
    track_ids: np.ndarray,
    detection_frames: np.ndarray,
    long_track_frames: int = 30,
) -> SingleTargetResult:
    """Metrics of one clip from the tracker's (frame, id) rows and the detector's frame column."""
    det = np.unique(np.asarray(detection_frames, dtype=np.int64))
    runs = trajectories(track_frames, track_ids)
    lengths = np.array([n for _, _, n in runs], dtype=np.int64)
    tracked_frames = np.unique(np.asarray(track_frames, dtype=np.int64))
    matched = int(np.isin(tracked_frames, det).sum())
    # frames of long trajectories (a frame counts once even if two long runs overlap in it)
    long_fr = [np.arange(f0, f0 + n) for _, f0, n in runs if n > long_track_frames]
    long_set = np.unique(np.concatenate(long_fr)) if long_fr else np.zeros(0, np.int64)
    long_frames = int(np.isin(long_set, det).sum())
    n_det = len(det)
    return SingleTargetResult(
        NOT=int(len(np.unique(track_ids))),
        TL=int(lengths.max()) if len(lengths) else 0,
        ATL=float(lengths.mean()) if len(lengths) else 0.0,
        MR=100.0 * matched / n_det if n_det else 0.0,
        LTMR=100.0 * long_frames / n_det if n_det else 0.0,
        trajectory_lengths=tuple(int(v) for v in lengths),
        detected_frames=n_det,
        matched_frames=matched,
        long_frames=long_frames,
    )


def pool_single_target(results: list[SingleTargetResult]) -> dict:
    """Table 2 over several clips: NOT summed, TL max, ATL over all trajectories, MR/LTMR over all frames."""
    lengths = [n for r in results for n in r.trajectory_lengths]
    det = sum(r.detected_frames for r in results)
    return {
        "NOT": int(sum(r.NOT for r in results)),
        "TL": int(max((r.TL for r in results), default=0)),
        "ATL": float(np.mean(lengths)) if lengths else 0.0,
        "MR": 100.0 * sum(r.matched_frames for r in results) / det if det else 0.0,
        "LTMR": 100.0 * sum(r.long_frames for r in results) / det if det else 0.0,
        "clips": len(results),
        "mean_TL": float(np.mean([r.TL for r in results])) if results else 0.0,
    }
