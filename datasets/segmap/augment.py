"""Training augmentations of segment batches (segmappy's set), numpy, vectorised over all points.

A batch is ``points`` [N, 3] + ``seg_index`` [N] (segment of every point, 0..B-1), as in
`uavloc.segments.preprocess`. Every function takes an explicit ``np.random.Generator`` so a
worker seeded once reproduces its batches. Point removals return a boolean keep-mask [N], so
the caller can filter any per-point attribute with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.segments.preprocess import segment_means


def _n_segments(seg_index: np.ndarray, n_segments: int | None) -> int:
    return int(n_segments) if n_segments is not None else (int(seg_index.max()) + 1 if len(seg_index) else 0)


def rank_within_segment(key: np.ndarray, seg_index: np.ndarray, n_segments: int) -> np.ndarray:
    """Rank [N] of each point's ``key`` among the points of its segment (0 = smallest)."""
    order = np.lexsort((key, seg_index))
    counts = np.bincount(seg_index, minlength=n_segments)
    starts = np.cumsum(counts) - counts
    rank = np.empty(len(key), dtype=np.int64)
    rank[order] = np.arange(len(key)) - starts[seg_index[order]]
    return rank


def random_rotation_z(
    points: np.ndarray,
    seg_index: np.ndarray,
    rng: np.random.Generator,
    max_angle_rad: float = np.pi,
    n_segments: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate each segment about the vertical through its centroid by U(-max, max).

    Returns (rotated points [N, 3], angles [B]).
    """
    seg_index = np.asarray(seg_index, dtype=np.int64)
    n = _n_segments(seg_index, n_segments)
    points = np.asarray(points, dtype=np.float64)
    angles = rng.uniform(-max_angle_rad, max_angle_rad, size=n)
    mean, _ = segment_means(points, seg_index, n)
    d = points - mean[seg_index]
    c, s = np.cos(angles)[seg_index], np.sin(angles)[seg_index]
    out = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    return out + mean[seg_index], angles


def _keep_counts(counts: np.ndarray, remove_frac: np.ndarray) -> np.ndarray:
    """Points to keep per segment after removing ``remove_frac`` of them (at least one)."""
    keep = counts - np.floor(remove_frac * counts).astype(np.int64)
    return np.minimum(counts, np.maximum(keep, 1))


def random_point_drop(
    seg_index: np.ndarray,
    rng: np.random.Generator,
    min_frac: float = 0.0,
    max_frac: float = 0.1,
    n_segments: int | None = None,
) -> np.ndarray:
    """Keep-mask [N] that removes a random fraction U(min_frac, max_frac) of each segment's points."""
    seg_index = np.asarray(seg_index, dtype=np.int64)
    n = _n_segments(seg_index, n_segments)
    counts = np.bincount(seg_index, minlength=n)
    keep_n = _keep_counts(counts, rng.uniform(min_frac, max_frac, size=n))
    rank = rank_within_segment(rng.random(len(seg_index)), seg_index, n)
    return rank < keep_n[seg_index]


def random_plane_cut(
    points: np.ndarray,
    seg_index: np.ndarray,
    rng: np.random.Generator,
    min_frac: float = 0.0,
    max_frac: float = 0.5,
    n_segments: int | None = None,
) -> np.ndarray:
    """Keep-mask [N] that slices each segment with a random plane, removing U(min, max) of it.

    The plane normal is uniform on the sphere; the points farthest along it are removed, so each
    segment keeps a fraction in [1 - max_frac, 1 - min_frac] of its points (floor rounding,
    never fewer than one) on one side of a plane.
    """
    seg_index = np.asarray(seg_index, dtype=np.int64)
    n = _n_segments(seg_index, n_segments)
    normals = rng.normal(size=(n, 3))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    remove = rng.uniform(min_frac, max_frac, size=n)
    height = np.einsum("ij,ij->i", np.asarray(points, dtype=np.float64), normals[seg_index])
    counts = np.bincount(seg_index, minlength=n)
    rank = rank_within_segment(height, seg_index, n)
    return rank < _keep_counts(counts, remove)[seg_index]


def jitter(points: np.ndarray, rng: np.random.Generator, sigma_m: float = 0.01) -> np.ndarray:
    """Add isotropic Gaussian noise of ``sigma_m`` metres to every point."""
    points = np.asarray(points, dtype=np.float64)
    return points + rng.normal(scale=sigma_m, size=points.shape)


@dataclass(frozen=True)
class AugmentConfig:
    """segmappy's defaults: rotation +-180 deg, drop 0-10 %, plane cut 0-50 %; jitter off."""

    max_angle_rad: float = np.pi
    drop_min: float = 0.0
    drop_max: float = 0.1
    cut_min: float = 0.0
    cut_max: float = 0.5
    cut_probability: float = 1.0
    jitter_sigma_m: float = 0.0


def augment_batch(
    points: np.ndarray,
    seg_index: np.ndarray,
    rng: np.random.Generator,
    config: AugmentConfig = AugmentConfig(),
    n_segments: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Drop, cut, rotate and jitter a batch; returns (points, seg_index) of the kept points.

    Segments keep their index (none becomes empty), so labels aligned with segments stay valid.
    """
    seg_index = np.asarray(seg_index, dtype=np.int64)
    n = _n_segments(seg_index, n_segments)
    points = np.asarray(points, dtype=np.float64)
    if config.drop_max > 0:
        keep = random_point_drop(seg_index, rng, config.drop_min, config.drop_max, n)
        points, seg_index = points[keep], seg_index[keep]
    if config.cut_max > 0 and config.cut_probability > 0:
        keep = random_plane_cut(points, seg_index, rng, config.cut_min, config.cut_max, n)
        skip = rng.random(n) >= config.cut_probability
        keep |= skip[seg_index]
        points, seg_index = points[keep], seg_index[keep]
    if config.max_angle_rad > 0:
        points, _ = random_rotation_z(points, seg_index, rng, config.max_angle_rad, n)
    if config.jitter_sigma_m > 0:
        points = jitter(points, rng, config.jitter_sigma_m)
    return points, seg_index
