"""Association costs and the linear assignment (scipy's Jonker-Volgenant ``linear_sum_assignment``)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavloc.detect.nms import box_iou

__all__ = ["iou_matrix", "iou_distance", "fuse_score", "linear_assignment", "embedding_distance"]


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU ``(len(a), len(b))`` of ``x1 y1 x2 y2`` boxes (``uavloc.detect.nms.box_iou``)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    return box_iou(a, b)


def iou_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``1 - IoU`` cost matrix."""
    return 1.0 - iou_matrix(a, b)


def fuse_score(cost: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """ByteTrack's score fusion: ``1 - (1 - cost) * score`` (confident detections are cheaper)."""
    if cost.size == 0:
        return cost
    return 1.0 - (1.0 - cost) * np.asarray(scores, dtype=np.float64)[None, :]


def embedding_distance(track_features: np.ndarray, det_features: np.ndarray) -> np.ndarray:
    """Cosine distance in ``[0, 2]`` between L2-normalised feature rows."""
    t = _normalise(np.asarray(track_features, dtype=np.float64))
    d = _normalise(np.asarray(det_features, dtype=np.float64))
    if len(t) == 0 or len(d) == 0:
        return np.zeros((len(t), len(d)))
    return np.clip(1.0 - t @ d.T, 0.0, 2.0)


def _normalise(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


def linear_assignment(cost: np.ndarray, thresh: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-cost matching that refuses pairs costing more than ``thresh``.

    Returns ``(matches (K, 2), unmatched_rows, unmatched_cols)``. Pairs above the threshold are
    made prohibitively expensive before solving, so they never displace a valid pair (as ``lap``'s
    ``cost_limit`` does).
    """
    n, m = cost.shape
    if n == 0 or m == 0:
        return np.empty((0, 2), dtype=int), np.arange(n), np.arange(m)
    big = 1e6
    c = np.where(cost > thresh, big, cost)
    rows, cols = linear_sum_assignment(c)
    keep = c[rows, cols] <= thresh
    rows, cols = rows[keep], cols[keep]
    unmatched_r = np.setdiff1d(np.arange(n), rows)
    unmatched_c = np.setdiff1d(np.arange(m), cols)
    return np.stack([rows, cols], 1).astype(int), unmatched_r, unmatched_c
