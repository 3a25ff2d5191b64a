"""Top-down (orthographic) rasterisation of meshes into a height grid and an orthophoto, in numpy.

Used to give a mesh-only map a DSM (for ``height_at``) and an orthophoto: every grid cell centre
takes the highest surface above it. Vectorised over (triangle, covered cell) pairs in chunks; a
vertical wall covers no cell centre and is skipped (its top edge is part of the roof triangles).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from .mesh import TexturedMesh

__all__ = ["rasterize_topdown"]

_CHUNK_PAIRS = 2_000_000


def _mesh_pass(mesh: TexturedMesh, x0, y0, dx, dy, H, W, z_best, rgb):
    v = mesh.vertices
    c = (v[:, 0] - x0) / dx
    r = (y0 - v[:, 1]) / dy
    tri = mesh.faces
    tc, tr, tz = c[tri], r[tri], v[tri, 2]
    cmin = np.clip(np.ceil(tc.min(1)), 0, W).astype(np.int64)
    cmax = np.clip(np.floor(tc.max(1)), -1, W - 1).astype(np.int64)
    rmin = np.clip(np.ceil(tr.min(1)), 0, H).astype(np.int64)
    rmax = np.clip(np.floor(tr.max(1)), -1, H - 1).astype(np.int64)
    bw, bh = np.maximum(cmax - cmin + 1, 0), np.maximum(rmax - rmin + 1, 0)
    count = bw * bh
    area = (tc[:, 1] - tc[:, 0]) * (tr[:, 2] - tr[:, 0]) - (tc[:, 2] - tc[:, 0]) * (tr[:, 1] - tr[:, 0])
    faces = np.flatnonzero((count > 0) & (np.abs(area) > 1e-12))
    cum = np.cumsum(count[faces])
    start = 0
    while start < len(faces):
        base = cum[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(cum, base + _CHUNK_PAIRS, side="right")))
        f = faces[start:stop]
        start = stop
        rep = np.repeat(f, count[f])
        k = np.arange(len(rep)) - np.repeat(np.cumsum(count[f]) - count[f], count[f])
        pc = cmin[rep] + k % bw[rep]
        pr = rmin[rep] + k // bw[rep]
        # barycentrics of (pc, pr) in triangle rep
        c0, c1, c2 = tc[rep].T
        r0, r1, r2 = tr[rep].T
        a = area[rep]
        l1 = ((pc - c0) * (r2 - r0) - (c2 - c0) * (pr - r0)) / a
        l2 = ((c1 - c0) * (pr - r0) - (pc - c0) * (r1 - r0)) / a
        l0 = 1 - l1 - l2
        eps = -1e-9
        ok = (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
        if not np.any(ok):
            continue
        rep, pc, pr, l0, l1, l2 = rep[ok], pc[ok], pr[ok], l0[ok], l1[ok], l2[ok]
        z = l0 * tz[rep, 0] + l1 * tz[rep, 1] + l2 * tz[rep, 2]
        cell = pr * W + pc
        order = np.lexsort((z, cell))
        last = np.r_[cell[order][1:] != cell[order][:-1], True]
        win = order[last]
        cell_w, z_w = cell[win], z[win]
        better = ~(z_w <= z_best.ravel()[cell_w])  # NaN best -> better
        win, cell_w, z_w = win[better], cell_w[better], z_w[better]
        z_best.ravel()[cell_w] = z_w
        if rgb is not None:
            rgb.reshape(-1, 3)[cell_w] = _colour(mesh, rep[win], l0[win], l1[win], l2[win])


def _colour(mesh: TexturedMesh, f: np.ndarray, l0, l1, l2) -> np.ndarray:
    idx = mesh.faces[f]
    w = np.stack([l0, l1, l2], axis=1)[..., None]
    if not mesh.textured:
        col = (mesh.vertex_colors[idx].astype(np.float64) * w).sum(1)
        return np.clip(np.rint(col), 0, 255).astype(np.uint8)
    uv = (mesh.uv[idx] * w).sum(1) % 1.0
    th, tw = mesh.texture.shape[:2]
    mx = (uv[:, 0] * tw - 0.5).astype(np.float32)[None]
    my = (uv[:, 1] * th - 0.5).astype(np.float32)[None]
    return cv2.remap(mesh.texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[0]


def rasterize_topdown(
    meshes: Sequence[TexturedMesh],
    x0: float,
    y0: float,
    resolution_m: tuple[float, float],
    shape: tuple[int, int],
    colour: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Highest surface of ``meshes`` at the cell centres ``(x0 + c dx, y0 - r dy)`` -> ``(z float32 [H, W]
    (NaN = no surface), rgb uint8 [H, W, 3] or None)``."""
    H, W = shape
    dx, dy = resolution_m
    z = np.full((H, W), np.nan)
    rgb = np.zeros((H, W, 3), np.uint8) if colour else None
    for m in meshes:
        _mesh_pass(m, x0, y0, dx, dy, H, W, z, rgb)
    return z.astype(np.float32), rgb
