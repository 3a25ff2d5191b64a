"""Eigenvalue shape features of segments (Weinmann et al.), SegMatch's hand-crafted baseline.

For each segment: the 3x3 covariance C = (1/n) sum (p - mean)(p - mean)^T, its eigenvalues
sorted l1 >= l2 >= l3 >= 0 and normalised to e_i = l_i / (l1 + l2 + l3), then

  linearity           (e1 - e2) / e1
  planarity           (e2 - e3) / e1
  scattering          e3 / e1
  omnivariance        (e1 e2 e3)^(1/3)
  anisotropy          (e1 - e3) / e1
  eigen_entropy       -sum_i e_i ln e_i          (0 ln 0 taken as 0)
  change_of_curvature e3 / (e1 + e2 + e3)        (= e3 after normalisation)

so a line gives linearity ~1, a plane planarity ~1, an isotropic blob scattering ~1.
Names are SegMatch's (``eigenvalue_based.cpp``). Values are *not* comparable with the numbers in
SegMatch's exported ``features_database.csv``: that code sorts the eigenvalues ascending, divides
by the smallest one and by dataset-specific maxima, and groups the entropy sum differently;
the formulas above are the published definitions. Segments whose covariance is zero (fewer
than two distinct points) get NaN.
"""

from __future__ import annotations

import numpy as np

from uavloc.segments.preprocess import _check_batch, segment_means

EIGEN_FEATURE_NAMES = (
    "linearity",
    "planarity",
    "scattering",
    "omnivariance",
    "anisotropy",
    "eigen_entropy",
    "change_of_curvature",
)


def segment_covariances(
    points: np.ndarray, seg_index: np.ndarray, n_segments: int | None = None
) -> np.ndarray:
    """Population covariance [B, 3, 3] of every segment (two-pass: centred products)."""
    points, seg_index, n_segments = _check_batch(points, seg_index, n_segments)
    mean, counts = segment_means(points, seg_index, n_segments)
    d = points - mean[seg_index]
    n = np.maximum(counts, 1)
    cov = np.empty((n_segments, 3, 3))
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):  # six products, not a loop over points
        cov[:, a, b] = cov[:, b, a] = (
            np.bincount(seg_index, weights=d[:, a] * d[:, b], minlength=n_segments) / n
        )
    return cov


def normalised_eigenvalues(cov: np.ndarray) -> np.ndarray:
    """Eigenvalues [B, 3] of stacked covariances, descending, clipped at 0, summing to 1 (NaN if all 0)."""
    lam = np.clip(np.linalg.eigvalsh(cov)[:, ::-1], 0.0, None)
    total = lam.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, lam / total, np.nan)


def eigen_features(points: np.ndarray, seg_index: np.ndarray, n_segments: int | None = None) -> np.ndarray:
    """The seven features [B, 7] float64 in the order of `EIGEN_FEATURE_NAMES` (formulas: module doc)."""
    e = normalised_eigenvalues(segment_covariances(points, seg_index, n_segments))
    e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        entropy = -np.sum(np.where(e > 0, e * np.log(np.where(e > 0, e, 1.0)), 0.0), axis=1)
        entropy = np.where(np.isnan(e1), np.nan, entropy)
        return np.stack(
            [
                (e1 - e2) / e1,
                (e2 - e3) / e1,
                e3 / e1,
                np.cbrt(e1 * e2 * e3),
                (e1 - e3) / e1,
                entropy,
                e3 / (e1 + e2 + e3),
            ],
            axis=1,
        )
