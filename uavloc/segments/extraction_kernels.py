"""numba passes of ``extraction.extract_segments``: masks + depth -> voxel-downsampled world points.

The numpy path makes ~40 full-size temporaries per frame (nonzero, gathers, stacks, a keyed
``unique`` sort, one bincount per coordinate): 16-18 ms for a 640x480 indoor frame's masks at
pixel stride 2, the front end's second-largest cost after the segmenter
(``benchmarks/maskrcnn_extraction.py``). These kernels read each sampled mask pixel once and
group each segment's points into voxels with a hash table instead of sorting keys. The arithmetic
is the numpy path's in the same order (sums accumulate in pixel order, as ``np.bincount`` does),
so the voxels equal it up to the rounding of the camera-to-world product (tested on the real TUM
frame); within a segment they come in first-seen order, not the keyed ``unique``'s. Only a strided
subsample of a segment's points (``Navigator.measured_points``) sees the order, and either is
spread over the whole segment. A segment whose
voxel box has more than ``max_cells`` cells (its linear cell key would overflow) sends the frame to
the numpy path. They release the GIL, so the threaded front end (``navigation.realtime``)
overlaps them with the filter. Without numba (or with ``UAVLOC_NO_NUMBA=1``) the numpy path runs.
"""

from __future__ import annotations

import numpy as np

from uavloc.numba_support import HAVE_NUMBA, numba  # the numpy path runs without it

__all__ = ["HAVE_NUMBA", "sample_masks", "voxel_segments"]


def _sample_masks(masks, kept, step, depth, zmin, zmax):
    """Per kept mask: sampled pixel count and (u, v) sums (the 2D centre), and the count of those
    with valid depth."""
    n = kept.shape[0]
    h, w = depth.shape
    area = np.zeros(n)
    usum = np.zeros(n)
    vsum = np.zeros(n)
    valid = np.zeros(n, np.int64)
    for j in range(n):
        k = kept[j]
        for v in range(0, h, step):
            for u in range(0, w, step):
                if masks[k, v, u]:
                    area[j] += 1.0
                    usum[j] += u
                    vsum[j] += v
                    z = depth[v, u]
                    if np.isfinite(z) and z >= zmin and z <= zmax:
                        valid[j] += 1
    return area, usum, vsum, valid


def _voxel_segments(
    masks, kept, take, counts, step, depth, zmin, zmax, K, T, rgb, palette, voxel_m, max_cells
):
    """Back-project the valid sampled pixels of the masks ``kept[take]`` (``counts`` of them each,
    `sample_masks`' ``valid``) into the world and average them per (segment, voxel); segments in
    ``take`` order, voxels first-seen within each.

    Returns voxel points [m, 3], colour sums' means [m, 3] (float), the voxel's segment (index into
    ``take``) [m], per-segment raw point counts and world-coordinate sums; ``ok`` False when a
    segment's box exceeds ``max_cells`` (the caller takes the numpy path).
    """
    h, w = depth.shape
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    n = take.shape[0]
    total = 0
    for j in range(n):  # at most one voxel per point
        total += counts[j]
    out_p = np.empty((total, 3))
    out_c = np.empty((total, 3))
    out_s = np.empty(total, np.int64)
    raw = np.zeros(n)
    psum = np.zeros((n, 3))
    m = 0
    use_rgb = rgb.shape[0] > 0
    for j in range(n):
        k = kept[take[j]]
        c = counts[j]
        pw = np.empty((c, 3))
        col = np.empty((c, 3))
        i = 0
        for v in range(0, h, step):
            for u in range(0, w, step):
                if masks[k, v, u]:
                    z = depth[v, u]
                    if np.isfinite(z) and z >= zmin and z <= zmax:
                        z64 = np.float64(z)
                        x = (u - cx) * (z64 / fx)
                        y = (v - cy) * (z64 / fy)
                        for a in range(3):
                            pw[i, a] = T[a, 0] * x + T[a, 1] * y + T[a, 2] * z64 + T[a, 3]
                            psum[j, a] += pw[i, a]
                            col[i, a] = rgb[v, u, a] if use_rgb else palette[take[j], a]
                        i += 1
        raw[j] = c
        if voxel_m <= 0.0:  # no downsampling: every point is its own voxel
            for i in range(c):
                for a in range(3):
                    out_p[m, a] = pw[i, a]
                    out_c[m, a] = col[i, a]
                out_s[m] = j
                m += 1
            continue
        cells = np.empty((c, 3), np.int64)
        lo = np.full(3, np.iinfo(np.int64).max)
        hi = np.full(3, np.iinfo(np.int64).min)
        for i in range(c):
            for a in range(3):
                cell = np.int64(np.floor(pw[i, a] / voxel_m))
                cells[i, a] = cell
                lo[a] = min(lo[a], cell)
                hi[a] = max(hi[a], cell)
        e0, e1, e2 = hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1
        if float(e0) * float(e1) * float(e2) > max_cells:
            return out_p[:0], out_c[:0], out_s[:0], raw, psum, False
        # open-addressing hash of the cell keys (a dense grid over a wall's box would be ~1M cells);
        # voxel ids in first-seen (pixel raster) order: sorting the keys cost more than the rest
        bits = 6
        while (1 << bits) < 2 * c:
            bits += 1
        size = 1 << bits
        table = np.full(size, -1, np.int64)
        voxel_id = np.empty(size, np.int64)
        point_voxel = np.empty(c, np.int64)
        first = m
        for i in range(c):
            key = ((cells[i, 0] - lo[0]) * e1 + cells[i, 1] - lo[1]) * e2 + cells[i, 2] - lo[2]
            slot = np.int64((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(64 - bits))
            while table[slot] != -1 and table[slot] != key:
                slot = (slot + 1) & (size - 1)
            if table[slot] == -1:
                table[slot] = key
                voxel_id[slot] = m
                m += 1
            point_voxel[i] = voxel_id[slot]
        for q in range(first, m):
            out_s[q] = j
            for a in range(3):
                out_p[q, a] = 0.0
                out_c[q, a] = 0.0
        nv = np.zeros(m - first)
        for i in range(c):  # sums in point order, as np.bincount over the unique's inverse
            q = point_voxel[i]
            nv[q - first] += 1.0
            for a in range(3):
                out_p[q, a] += pw[i, a]
                out_c[q, a] += col[i, a]
        for q in range(first, m):
            for a in range(3):
                out_p[q, a] /= nv[q - first]
                out_c[q, a] /= nv[q - first]
    return out_p[:m], out_c[:m], out_s[:m], raw, psum, True


if HAVE_NUMBA:
    _jit = numba.njit(cache=True, nogil=True)
    sample_masks = _jit(_sample_masks)
    voxel_segments = _jit(_voxel_segments)
else:  # pragma: no cover - depends on the install
    sample_masks = voxel_segments = None
