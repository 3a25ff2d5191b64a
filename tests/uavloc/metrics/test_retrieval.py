"""Retrieval metrics against independent references (scipy's Mann-Whitney U, brute-force loops)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from uavloc.errors import InputError
from uavloc.metrics.retrieval import (
    pair_distances,
    pair_roc_auc,
    retrieval_topk,
    roc_auc_from_scores,
    roc_curve,
)


def _toy(seed: int = 0, n_ids: int = 12, per: int = 4, noise: float = 0.6):
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(n_ids, 8))
    ids = np.repeat(np.arange(n_ids), per)
    return centres[ids] + noise * rng.normal(size=(len(ids), 8)), ids


def test_auc_equals_mann_whitney_u():
    rng = np.random.default_rng(1)
    scores = np.round(rng.normal(size=300), 1)  # rounding creates ties
    positive = rng.random(300) < 0.3
    u = mannwhitneyu(scores[positive], scores[~positive]).statistic
    assert roc_auc_from_scores(scores, positive) == pytest.approx(u / (positive.sum() * (~positive).sum()))


def test_pair_auc_and_subsampled_estimate():
    emb, ids = _toy()
    dist, same = pair_distances(emb, ids)
    assert len(dist) == len(ids) * (len(ids) - 1) // 2
    i, j = np.triu_indices(len(ids), 1)
    np.testing.assert_allclose(dist, np.linalg.norm(emb[i] - emb[j], axis=1))
    exact = pair_roc_auc(emb, ids, max_pairs=None)
    assert 0.8 < exact < 1.0
    assert pair_roc_auc(emb, ids, max_pairs=500, seed=3) == pytest.approx(exact, abs=0.06)


def test_topk_against_brute_force():
    emb, ids = _toy(noise=1.2)
    ids = ids.copy()
    ids[0] = 99  # an identity with a single observation: skipped
    got = retrieval_topk(emb, ids, ks=(1, 3))
    d = np.linalg.norm(emb[:, None] - emb[None], axis=2)
    np.fill_diagonal(d, np.inf)
    want = {}
    for k in (1, 3):
        hits = [np.any(ids[np.argsort(d[q], kind="stable")[:k]] == ids[q]) for q in range(len(ids)) if q != 0]
        want[k] = float(np.mean(hits))
    assert got == pytest.approx(want)


def test_roc_curve_is_monotone_from_0_to_1():
    rng = np.random.default_rng(2)
    fpr, tpr = roc_curve(rng.normal(size=500), rng.random(500) < 0.5)
    assert fpr[0] == 0 and tpr[0] == 0 and fpr[-1] == 1 and tpr[-1] == 1
    assert np.all(np.diff(fpr) >= 0) and np.all(np.diff(tpr) >= 0)


def test_bad_shapes_and_nan():
    with pytest.raises(InputError):
        retrieval_topk(np.zeros((4, 2)), np.zeros(3))
    with pytest.raises(InputError, match="NaN"):
        pair_roc_auc(np.full((4, 2), np.nan), np.arange(4))
