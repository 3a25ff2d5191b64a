"""SegMap segment preprocessing: PCA alignment about z and "fit" voxelisation, batched.

A batch of segments is one flat point array ``points`` [N, 3] plus ``seg_index`` [N] (the
segment of every point, 0..B-1; sorted or not). Everything is vectorised over points and
segments (bincount / reduceat); nothing loops in Python per point or per segment. With numba the
per-point passes run in `preprocess_kernels` (same arithmetic, ~10x faster). Runtime and
training both call these functions, so a descriptor sees the same grid in both.

Voxel grid (segmappy's design): ``occupancy[b, i, j, k]`` with
  i along x: the segment's major horizontal principal axis after `align_to_principal_axis`,
  j along y: the minor horizontal axis (x, y, z stay right-handed),
  k along z: up, never rotated.
Each axis is scaled on its own ("fit") so the segment's extent along it spans V-1 voxel widths:
``u = (p - p_min) / max(extent, min_extent_m) * (V - 1)``; then ``center="mean"`` shifts ``u``
so the segment's mean lands at the grid centre (V-1)/2, and point u goes to voxel floor(u)
(points that fall outside the grid are dropped). ``scales`` are the raw metric extents
(x, y, z) in metres, before the min_extent_m floor, as segmappy feeds them to the CNN.
For torch's Conv3d add the channel axis: ``occupancy[:, None]`` is [B, 1, 32, 32, 16].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavloc.segments import preprocess_kernels as kernels
from uavloc.segments.segmappy_io import flatten_segments, seg_index_from_offsets

DEFAULT_VOXELS = (32, 32, 16)
# segmappy/SegMatch floor the extent at 0.1 m per voxel, i.e. (3.2, 3.2, 1.6) m on a 32x32x16 grid.
SEGMAPPY_MIN_EXTENT_M = (3.2, 3.2, 1.6)


CENTERS = ("mean", "min_max", "none")  # how a segment is placed in its voxel grid


def _check_batch(points: np.ndarray, seg_index: np.ndarray, n_segments: int | None):
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be [N, 3], got shape {points.shape}; fix: pass x y z columns")
    seg_index = np.asarray(seg_index).astype(np.int64, copy=False).reshape(-1)
    if len(seg_index) != len(points):
        raise ValueError(
            f"seg_index has {len(seg_index)} entries for {len(points)} points; fix: one per point"
        )
    if n_segments is None:
        n_segments = int(seg_index.max()) + 1 if len(seg_index) else 0
    if len(seg_index) and (seg_index.min() < 0 or seg_index.max() >= n_segments):
        raise ValueError(
            f"seg_index must lie in 0..{n_segments - 1}; fix: pass n_segments or renumber segments"
        )
    return points, seg_index, int(n_segments)


def _segment_min_max(
    points: np.ndarray, seg_index: np.ndarray, n_segments: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment min and max [B, 3] (zeros for empty segments) with one reduceat each."""
    if len(seg_index) > 1 and np.any(seg_index[1:] < seg_index[:-1]):
        order = np.argsort(seg_index, kind="stable")
        points, seg_index = points[order], seg_index[order]
    counts = np.bincount(seg_index, minlength=n_segments)
    nonempty = counts > 0
    starts = (np.cumsum(counts) - counts)[nonempty]
    lo = np.zeros((n_segments, 3))
    hi = np.zeros((n_segments, 3))
    if len(starts):
        lo[nonempty] = np.minimum.reduceat(points, starts, axis=0)
        hi[nonempty] = np.maximum.reduceat(points, starts, axis=0)
    return lo, hi


def segment_means(
    points: np.ndarray, seg_index: np.ndarray, n_segments: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment mean [B, 3] (zeros for empty segments) and point counts [B]."""
    counts = np.bincount(seg_index, minlength=n_segments)
    sums = np.stack(
        [np.bincount(seg_index, weights=points[:, a], minlength=n_segments) for a in range(3)], axis=1
    )
    return sums / np.maximum(counts, 1)[:, None], counts


def align_to_principal_axis(
    points: np.ndarray, seg_index: np.ndarray, n_segments: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate every segment about the vertical through its centroid so its major x-y axis is x.

    The major axis is that of the x-y covariance, at angle ``theta = atan2(2 c_xy, c_xx - c_yy) / 2``.
    The 180 degree ambiguity is resolved so the third central moment along the new x is >= 0
    (the long tail of the segment points to +x). Returns (aligned points [N, 3] float64, theta [B]),
    with ``aligned = Rz(-theta) (p - c) + c`` for centroid c; z is unchanged.
    """
    points, seg_index, n_segments = _check_batch(points, seg_index, n_segments)
    if kernels.HAVE_NUMBA and len(points):
        return _align_numba(points, seg_index, n_segments)
    mean, counts = segment_means(points, seg_index, n_segments)
    d = points - mean[seg_index]
    n = np.maximum(counts, 1)
    cxx = np.bincount(seg_index, weights=d[:, 0] * d[:, 0], minlength=n_segments) / n
    cxy = np.bincount(seg_index, weights=d[:, 0] * d[:, 1], minlength=n_segments) / n
    cyy = np.bincount(seg_index, weights=d[:, 1] * d[:, 1], minlength=n_segments) / n
    theta = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)
    c, s = np.cos(theta)[seg_index], np.sin(theta)[seg_index]
    x = c * d[:, 0] + s * d[:, 1]
    y = -s * d[:, 0] + c * d[:, 1]
    skew = np.bincount(seg_index, weights=x**3, minlength=n_segments)
    flip = skew < 0
    theta = np.where(flip, theta + np.pi, theta)
    sign = np.where(flip, -1.0, 1.0)[seg_index]
    aligned = np.stack([sign * x, sign * y, d[:, 2]], axis=1) + mean[seg_index]
    theta = (theta + np.pi) % (2 * np.pi) - np.pi
    return aligned, theta


def _align_numba(points: np.ndarray, seg_index: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """`align_to_principal_axis` with its per-point passes in numba (same arithmetic, same order)."""
    points = np.ascontiguousarray(points)
    counts, sums = kernels.segment_sums(points, seg_index, n)
    mean = sums / np.maximum(counts, 1)[:, None]
    moments = kernels.central_moments(points, seg_index, mean, n) / np.maximum(counts, 1)[:, None]
    theta = 0.5 * np.arctan2(2.0 * moments[:, 1], moments[:, 0] - moments[:, 2])
    c, s = np.cos(theta), np.sin(theta)
    _, skew = kernels.rotate(points, seg_index, mean, c, s, np.ones(n), True)
    flip = skew < 0
    theta = np.where(flip, theta + np.pi, theta)
    aligned, _ = kernels.rotate(points, seg_index, mean, c, s, np.where(flip, -1.0, 1.0), False)
    return aligned, (theta + np.pi) % (2 * np.pi) - np.pi


def voxelize(
    points: np.ndarray,
    seg_index: np.ndarray,
    n_segments: int | None = None,
    voxels: Sequence[int] = DEFAULT_VOXELS,
    min_extent_m: float | Sequence[float] = 0.1,
    center: str = "mean",
) -> tuple[np.ndarray, np.ndarray]:
    """Fit-scaled occupancy grids of a batch of segments (axes and scaling: see the module doc).

    ``min_extent_m`` floors each axis' extent (a float or one per axis; segmappy's choice is
    `SEGMAPPY_MIN_EXTENT_M`); ``center`` is "mean" (segmappy's default), "min_max" (bounding box
    centre at the grid centre) or "none" (minimum corner at voxel 0).
    Returns (occupancy float32 [B, Vx, Vy, Vz] in {0, 1}, scales float32 [B, 3] metres);
    empty segments give an empty grid and zero scales.
    """
    points, seg_index, n_segments = _check_batch(points, seg_index, n_segments)
    vox = np.asarray(voxels, dtype=np.int64).reshape(3)
    floor_m = np.broadcast_to(np.asarray(min_extent_m, dtype=np.float64), (3,))
    if np.any(vox < 1) or np.any(floor_m <= 0):
        raise ValueError(
            f"voxels {tuple(vox)} and min_extent_m {tuple(floor_m)} must be positive; fix: e.g. (32, 32, 16), 0.1"
        )
    if center not in CENTERS:
        raise ValueError(f"center must be 'mean', 'min_max' or 'none', got {center!r}; fix: pick one")
    if kernels.HAVE_NUMBA and len(points):
        points = np.ascontiguousarray(points)
        lo, hi = kernels.voxel_minmax(points, seg_index, n_segments)
        empty = np.bincount(seg_index, minlength=n_segments) == 0
        lo[empty], hi[empty] = 0.0, 0.0
    else:
        lo, hi = _segment_min_max(points, seg_index, n_segments)
    extent = hi - lo
    scale = np.maximum(extent, floor_m)
    if kernels.HAVE_NUMBA and len(points):
        shift = np.zeros((n_segments, 3))
        if center == "min_max":
            shift = (vox - 1) / 2.0 - (extent / scale * (vox - 1)) / 2.0
        grid = kernels.fill_grid(points, seg_index, lo, scale, vox, shift, center == "mean")
        return grid, extent.astype(np.float32)
    # same operation order as segmappy ((p - min) / scale * (V - 1)), so the extreme point lands on V - 1 exactly
    u = (points - lo[seg_index]) / scale[seg_index] * (vox - 1)
    if center == "mean":
        mean_u, _ = segment_means(u, seg_index, n_segments)
        u += ((vox - 1) / 2.0 - mean_u)[seg_index]
    elif center == "min_max":
        u += ((vox - 1) / 2.0 - (extent / scale * (vox - 1)) / 2.0)[seg_index]
    idx = np.floor(u).astype(np.int64)
    inside = np.all((idx >= 0) & (idx < vox), axis=1)
    occupancy = np.zeros((n_segments, *vox.tolist()), dtype=np.float32)
    flat = ((seg_index * vox[0] + idx[:, 0]) * vox[1] + idx[:, 1]) * vox[2] + idx[:, 2]
    occupancy.reshape(-1)[flat[inside]] = 1.0
    return occupancy, extent.astype(np.float32)


def prepare_segments(
    segments: list[np.ndarray],
    voxels: Sequence[int] = DEFAULT_VOXELS,
    min_extent_m: float | Sequence[float] = 0.1,
    center: str = "mean",
    align: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """List of [n_i, 3] segments -> (occupancy [B, Vx, Vy, Vz], scales [B, 3]): align, then voxelize."""
    points, offsets = flatten_segments(segments)
    seg_index = seg_index_from_offsets(offsets)
    n = len(offsets) - 1
    if align:
        points, _ = align_to_principal_axis(points, seg_index, n)
    return voxelize(points, seg_index, n, voxels=voxels, min_extent_m=min_extent_m, center=center)
