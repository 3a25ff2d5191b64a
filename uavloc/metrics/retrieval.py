"""Descriptor quality: same-vs-different pair ROC AUC and top-k retrieval of other observations."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist
from scipy.stats import rankdata

from uavloc.errors import InputError


def _check(embeddings: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    embeddings = np.asarray(embeddings, dtype=np.float64)
    ids = np.asarray(ids)
    if embeddings.ndim != 2 or ids.shape != (embeddings.shape[0],):
        raise InputError(f"embeddings must be [N,D] and ids [N], got {embeddings.shape} and {ids.shape}")
    if not np.all(np.isfinite(embeddings)):
        raise InputError("embeddings contain NaN or Inf")
    return embeddings, ids


def pair_distances(
    embeddings: np.ndarray, ids: np.ndarray, max_pairs: int | None = None, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """L2 distance and same-identity flag of every unordered pair (a seeded subset above ``max_pairs``)."""
    embeddings, ids = _check(embeddings, ids)
    n = embeddings.shape[0]
    n_pairs = n * (n - 1) // 2
    if max_pairs is None or n_pairs <= max_pairs:
        dist = pdist(embeddings)
        i, j = np.triu_indices(n, k=1)
    else:
        rng = np.random.default_rng(seed)
        i = rng.integers(0, n, size=max_pairs)
        j = rng.integers(0, n - 1, size=max_pairs)
        j = j + (j >= i)  # never pair a sample with itself
        dist = np.linalg.norm(embeddings[i] - embeddings[j], axis=1)
    return dist, ids[i] == ids[j]


def roc_auc_from_scores(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve: P(score of a positive > score of a negative), ties counted half."""
    positive = np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def pair_roc_auc(
    embeddings: np.ndarray, ids: np.ndarray, max_pairs: int | None = 2_000_000, seed: int = 0
) -> float:
    """ROC AUC of "same segment" predicted by small descriptor distance, over pairs of observations."""
    dist, same = pair_distances(embeddings, ids, max_pairs, seed)
    return roc_auc_from_scores(-dist, same)


def roc_curve(scores: np.ndarray, positive: np.ndarray, n_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """False- and true-positive rates at ``n_points`` score thresholds (for plots)."""
    positive = np.asarray(positive, dtype=bool)
    order = np.argsort(-np.asarray(scores), kind="stable")
    tp = np.cumsum(positive[order])
    fp = np.cumsum(~positive[order])
    pick = np.unique(np.linspace(0, len(order) - 1, n_points).astype(int))
    tpr = np.concatenate([[0.0], tp[pick] / max(tp[-1], 1)])
    fpr = np.concatenate([[0.0], fp[pick] / max(fp[-1], 1)])
    return fpr, tpr


def retrieval_topk(embeddings: np.ndarray, ids: np.ndarray, ks: tuple[int, ...] = (1, 5)) -> dict[int, float]:
    """Fraction of queries whose k nearest *other* observations include one of the same identity.

    Queries whose identity has no other observation are skipped (nothing can be retrieved).
    """
    embeddings, ids = _check(embeddings, ids)
    n = embeddings.shape[0]
    _, inverse, counts = np.unique(ids, return_inverse=True, return_counts=True)
    valid = counts[inverse] > 1
    if n < 2 or not valid.any():
        return {k: float("nan") for k in ks}
    k_max = min(max(ks) + 1, n)
    _, neighbours = cKDTree(embeddings).query(embeddings, k=k_max)
    neighbours = neighbours.reshape(n, k_max)
    # Drop the query itself wherever it appears (duplicates can tie with it at distance 0).
    not_self = neighbours != np.arange(n)[:, None]
    hits = (ids[neighbours] == ids[:, None]) & not_self
    rank_of_others = np.cumsum(not_self, axis=1)
    result = {}
    for k in ks:
        within = hits & (rank_of_others <= k)
        result[k] = float(within.any(axis=1)[valid].mean())
    return result


def standardize(features: np.ndarray) -> np.ndarray:
    """Zero-mean unit-variance columns, so hand-made features of very different scales weigh alike in L2."""
    features = np.asarray(features, dtype=np.float64)
    std = features.std(axis=0)
    return (features - features.mean(axis=0)) / np.where(std > 1e-12, std, 1.0)
