"""numba passes over the points for ``preprocess.align_to_principal_axis`` and ``voxelize``.

The numpy path there makes ~40 full-size temporaries per batch (bincounts, gathers, stacks): 21 ms
for a 640x480 indoor frame's 85k segment points, more than the SegMap CNN itself
(``benchmarks/segmap_runtime_throughput.py``). These kernels make one pass per step with the same
arithmetic in the same order (sums accumulate in point order, as ``np.bincount`` does; the
per-segment trigonometry stays in numpy), so they give the numpy path's grids (tested on real
segments). They release the GIL, so a threaded front end (``navigation.realtime``) overlaps them
with the filter. Without numba (or with ``UAVLOC_NO_NUMBA=1``) the numpy path runs.
"""

from __future__ import annotations

import numpy as np

from uavloc.numba_support import HAVE_NUMBA, numba  # numpy paths run without it

__all__ = ["HAVE_NUMBA", "segment_sums", "central_moments", "rotate", "voxel_minmax", "fill_grid"]


def _segment_sums(points, seg, n):
    """Per segment: point count and coordinate sums (point order, as np.bincount)."""
    counts = np.zeros(n, np.int64)
    sums = np.zeros((n, 3))
    for i in range(points.shape[0]):
        s = seg[i]
        counts[s] += 1
        for a in range(3):
            sums[s, a] += points[i, a]
    return counts, sums


def _central_moments(points, seg, mean, n):
    """Per segment sums of dx*dx, dx*dy, dy*dy about ``mean``."""
    out = np.zeros((n, 3))
    for i in range(points.shape[0]):
        s = seg[i]
        dx = points[i, 0] - mean[s, 0]
        dy = points[i, 1] - mean[s, 1]
        out[s, 0] += dx * dx
        out[s, 1] += dx * dy
        out[s, 2] += dy * dy
    return out


def _rotate(points, seg, mean, c, s_, sign, with_skew):
    """Points turned about z through their segment's mean: ``sign * Rz(-theta) (p - mean) + mean``
    (z kept), and per segment the sum of x'^3 before the sign (when ``with_skew``)."""
    n = mean.shape[0]
    out = np.empty_like(points)
    skew = np.zeros(n)
    for i in range(points.shape[0]):
        s = seg[i]
        dx = points[i, 0] - mean[s, 0]
        dy = points[i, 1] - mean[s, 1]
        x = c[s] * dx + s_[s] * dy
        y = -s_[s] * dx + c[s] * dy
        if with_skew:
            skew[s] += x * x * x
        out[i, 0] = sign[s] * x + mean[s, 0]
        out[i, 1] = sign[s] * y + mean[s, 1]
        out[i, 2] = (points[i, 2] - mean[s, 2]) + mean[s, 2]
    return out, skew


def _voxel_minmax(points, seg, n):
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    for i in range(points.shape[0]):
        s = seg[i]
        for a in range(3):
            v = points[i, a]
            if v < lo[s, a]:
                lo[s, a] = v
            if v > hi[s, a]:
                hi[s, a] = v
    return lo, hi


def _fill_grid(points, seg, lo, scale, vox, shift, mean_centre):
    """Occupancy [n, X, Y, Z] of ``floor(u + shift)`` with ``u = (p - lo) / scale * (V - 1)``;
    with ``mean_centre`` the shift is instead the one that moves each segment's mean u to the centre."""
    m = points.shape[0]
    n = lo.shape[0]
    u = np.empty((m, 3))
    if mean_centre:
        usum = np.zeros((n, 3))
        counts = np.zeros(n, np.int64)
    for i in range(m):
        s = seg[i]
        for a in range(3):
            u[i, a] = (points[i, a] - lo[s, a]) / scale[s, a] * (vox[a] - 1)
        if mean_centre:
            counts[s] += 1
            for a in range(3):
                usum[s, a] += u[i, a]
    if mean_centre:
        shift = np.empty((n, 3))
        for s in range(n):
            for a in range(3):
                shift[s, a] = (vox[a] - 1) / 2.0 - usum[s, a] / max(counts[s], 1)
    grid = np.zeros((n, vox[0], vox[1], vox[2]), np.float32)
    for i in range(m):
        s = seg[i]
        i0 = np.int64(np.floor(u[i, 0] + shift[s, 0]))
        i1 = np.int64(np.floor(u[i, 1] + shift[s, 1]))
        i2 = np.int64(np.floor(u[i, 2] + shift[s, 2]))
        if 0 <= i0 < vox[0] and 0 <= i1 < vox[1] and 0 <= i2 < vox[2]:
            grid[s, i0, i1, i2] = 1.0
    return grid


if HAVE_NUMBA:
    _jit = numba.njit(cache=True, nogil=True)
    segment_sums = _jit(_segment_sums)
    central_moments = _jit(_central_moments)
    rotate = _jit(_rotate)
    voxel_minmax = _jit(_voxel_minmax)
    fill_grid = _jit(_fill_grid)
else:  # pragma: no cover - depends on the install
    segment_sums = central_moments = rotate = voxel_minmax = fill_grid = None
