"""Eigenvalue features against a per-segment np.cov + eigvalsh reference and on known shapes."""

from __future__ import annotations

import numpy as np

from uavloc.segments.eigen_features import EIGEN_FEATURE_NAMES, eigen_features
from uavloc.segments.segmappy_io import flatten_segments, seg_index_from_offsets


def reference(segment: np.ndarray) -> np.ndarray:
    lam = np.sort(np.linalg.eigvalsh(np.cov(segment.T, bias=True)))[::-1]
    e1, e2, e3 = np.clip(lam, 0, None) / np.clip(lam, 0, None).sum()
    entropy = -sum(e * np.log(e) for e in (e1, e2, e3) if e > 0)
    return np.array(
        [(e1 - e2) / e1, (e2 - e3) / e1, e3 / e1, (e1 * e2 * e3) ** (1 / 3), (e1 - e3) / e1, entropy, e3]
    )


def _batch(segments):
    points, offsets = flatten_segments(segments)
    return eigen_features(points, seg_index_from_offsets(offsets), len(segments))


def test_matches_reference():
    rng = np.random.default_rng(0)
    segments = [rng.normal(size=(int(rng.integers(5, 300)), 3)) * rng.uniform(0.1, 5, 3) @ _random_rotation(rng)
                + rng.normal(size=3) * 100 for _ in range(30)]  # fmt: skip
    got = _batch(segments)
    assert got.shape == (30, 7)
    for s, seg in enumerate(segments):
        np.testing.assert_allclose(got[s], reference(seg), rtol=1e-7, atol=1e-10)


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def test_known_shapes():
    rng = np.random.default_rng(1)
    line = np.outer(np.linspace(0, 10, 200), [0.6, 0.8, 0]) + rng.normal(size=(200, 3)) * 1e-3
    grid = np.stack(np.meshgrid(np.linspace(0, 5, 40), np.linspace(0, 5, 40)), -1).reshape(-1, 2)
    plane = np.c_[grid, rng.normal(size=len(grid)) * 1e-3] @ _random_rotation(rng)  # square: e1 = e2
    blob = rng.normal(size=(5000, 3))
    f = dict(zip(EIGEN_FEATURE_NAMES, _batch([line, plane, blob]).T))
    assert f["linearity"][0] > 0.99 and f["planarity"][0] < 0.01
    assert f["planarity"][1] > 0.95 and f["linearity"][1] < 0.05 and f["scattering"][1] < 0.01
    assert f["scattering"][2] > 0.9 and abs(f["eigen_entropy"][2] - np.log(3)) < 0.01
    np.testing.assert_allclose(f["linearity"] + f["planarity"] + f["scattering"], 1.0)


def test_degenerate_segments_are_nan():
    got = _batch([np.ones((5, 3)), np.zeros((0, 3)), np.random.default_rng(2).normal(size=(10, 3))])
    assert np.isnan(got[0]).all() and np.isnan(got[1]).all() and np.isfinite(got[2]).all()


def test_names_follow_segmatch():
    assert EIGEN_FEATURE_NAMES == (
        "linearity", "planarity", "scattering", "omnivariance", "anisotropy", "eigen_entropy", "change_of_curvature",
    )  # fmt: skip
