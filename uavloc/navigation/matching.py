"""Local-to-global segment matching (papers/002 Sec. 3.9): KD-tree top-k on descriptors, a combined
cost of descriptor distance, centroid distance and label consistency, a one-to-one assignment
(Hungarian, scipy) and a geometric-consistency check on the centroids.

cost(i, j) = w_desc * |d_i - d_j| + w_centroid * |c_i - c_j| (m) + w_label * [label_i != label_j]

Candidates are the k nearest map descriptors of each local segment (k = 5 as in the thesis) whose
centroid lies within ``max_centroid_m`` of the local (EKF-placed) centroid and whose descriptor
distance is at most ``max_desc_dist`` (off by default: descriptor scales differ between models). Geometric consistency:
rigid motion keeps distances, so for two matches ``|(|c_i - c_k|) - (|m_i - m_k|)|`` must stay below
``consistency_m``; matches are removed worst-first until every remaining pair agrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavloc.errors import InputError
from uavloc.segments.descriptor import DescriptorIndex

from .maps import LocalMap, SegmentMap

__all__ = ["MatchConfig", "Matches", "SegmentMatcher"]

_BIG = 1e9


@dataclass(frozen=True)
class MatchConfig:
    k: int = 5
    w_desc: float = 1.0
    w_centroid: float = 1.0
    w_label: float = 1.0
    max_centroid_m: float = 2.0
    max_cost: float = float("inf")
    max_desc_dist: float = float("inf")
    consistency_m: float = 0.3
    consistency_rel: float = 0.1


@dataclass
class Matches:
    """Matched pairs: ``local`` and ``map`` indices [M], their cost terms, and the candidate count."""

    local: np.ndarray
    map: np.ndarray
    cost: np.ndarray
    desc_dist: np.ndarray
    centroid_dist: np.ndarray
    n_candidates: int
    n_assigned: int

    def __len__(self) -> int:
        return len(self.local)

    def subset(self, keep: np.ndarray) -> Matches:
        """The matches selected by the boolean mask or index array ``keep`` (counts unchanged)."""
        return Matches(self.local[keep], self.map[keep], self.cost[keep], self.desc_dist[keep],
                       self.centroid_dist[keep], self.n_candidates, self.n_assigned)  # fmt: skip


class SegmentMatcher:
    """Matches local maps against one global map (its descriptor KD-tree is built once)."""

    def __init__(
        self, global_map: SegmentMap, config: MatchConfig = MatchConfig(), rows: np.ndarray | None = None
    ):
        """``rows``: the map segments that may be matched (boolean mask or indices; default all)."""
        if len(global_map) == 0:
            raise InputError("the global map is empty; build it from mapping frames that contain segments")
        if config.k < 1:
            raise InputError(f"match k={config.k}: must be >= 1 (the thesis uses 5)")
        self.map = global_map
        self.config = config
        self._rows = np.arange(len(global_map)) if rows is None else np.arange(len(global_map))[rows]
        self.index = DescriptorIndex(global_map.descriptors[self._rows]) if len(self._rows) else None

    def match(self, local: LocalMap) -> Matches:
        cfg = self.config
        q = len(local)
        empty = np.zeros(0, dtype=np.int64)
        if q == 0 or self.index is None:
            return Matches(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), 0, 0)
        if local.descriptors.shape[1] != self.map.descriptor_dim:
            raise InputError(
                f"local descriptors have dim {local.descriptors.shape[1]}, the map {self.map.descriptor_dim}; "
                "describe both with the same model"
            )
        d_desc, rows, _ = self.index.query(local.descriptors, k=cfg.k)  # [Q, k]
        rows = self._rows[rows]
        d_cent = np.linalg.norm(local.centroids_w[:, None, :] - self.map.centroids[rows], axis=-1)
        label_cost = (local.frame.labels[:, None] != self.map.labels[rows]).astype(np.float64)
        cost = cfg.w_desc * d_desc + cfg.w_centroid * d_cent + cfg.w_label * label_cost
        ok = (d_cent <= cfg.max_centroid_m) & (cost <= cfg.max_cost) & (d_desc <= cfg.max_desc_dist)
        n_candidates = int(ok.any(axis=1).sum())
        if n_candidates == 0:
            return Matches(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), 0, 0)
        # dense cost over the candidate map rows only (Q x U, U <= Q*k)
        uniq, inv = np.unique(rows[ok], return_inverse=True)
        C = np.full((q, len(uniq)), _BIG)
        qi = np.nonzero(ok)[0]
        C[qi, inv] = cost[ok]
        r, c = linear_sum_assignment(C)
        keep = C[r, c] < _BIG
        r, c = r[keep], c[keep]
        m = uniq[c]
        sel = np.array([np.flatnonzero(rows[i] == mj)[0] for i, mj in zip(r, m)], dtype=np.int64)
        matches = Matches(r, m, cost[r, sel], d_desc[r, sel], d_cent[r, sel], n_candidates, len(r))
        return self._consistent(local, matches)

    def _consistent(self, local: LocalMap, m: Matches) -> Matches:
        """Drop matches worst-first until all pairwise centroid distances agree (local vs map)."""
        if len(m) < 3:
            return m
        cfg = self.config
        a = local.centroids_c[m.local]  # frame-internal geometry, independent of the predicted pose
        b = self.map.centroids[m.map]
        da = np.linalg.norm(a[:, None] - a[None], axis=-1)
        db = np.linalg.norm(b[:, None] - b[None], axis=-1)
        bad = np.abs(da - db) > cfg.consistency_m + cfg.consistency_rel * db
        alive = np.ones(len(m), dtype=bool)
        while True:
            votes = (bad & alive[None, :] & alive[:, None]).sum(1)
            if votes.max() == 0 or alive.sum() <= 2:
                break
            worst = np.flatnonzero(votes == votes.max())
            alive[worst[np.argmax(m.cost[worst])]] = False
        return m.subset(alive)
