"""Terrain tiles of a GeoMap and view-frustum culling, in numpy (no GL).

A tile is a block of ``tile_cells x tile_cells`` DSM cells triangulated between cell centres (two
triangles per cell, diagonal from the north-east to the south-west corner); neighbouring tiles
share their border vertices so the surface has no cracks. Vertex positions are float32 offsets from
the tile's float64 ``origin`` (its centre), so a renderer can compose ``T_cw @ translate(origin)`` in
float64 and keep float32 error at the micrometre level. Triangles touching a NaN cell are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import PinholeCamera
from .geomap import GeoMap

__all__ = ["TerrainTile", "terrain_tiles", "grid_triangles", "frustum_planes", "boxes_in_frustum"]


@dataclass(eq=False)
class TerrainTile:
    """One tile: ``positions`` float32 ``[n, 3]`` relative to ``origin``, ``uv`` float32 ``[n, 2]`` into the
    map's orthophoto, ``indices`` uint32 ``[m, 3]``, world AABB ``lo, hi`` (float64), DSM vertex window."""

    origin: np.ndarray
    positions: np.ndarray
    uv: np.ndarray
    indices: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rows: tuple[int, int]
    cols: tuple[int, int]


def grid_triangles(valid: np.ndarray) -> np.ndarray:
    """Vertex-validity grid ``[nr, nc]`` -> int64 ``[m, 3]`` triangles over its cells (row-major vertex ids),
    skipping triangles with an invalid vertex."""
    nr, nc = valid.shape
    idx = np.arange(nr * nc).reshape(nr, nc)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()  # north-west, north-east
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()  # south-west, south-east
    tris = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    ok = valid.ravel()[tris].all(axis=1)
    return tris[ok]


def terrain_tiles(geomap: GeoMap, tile_cells: int = 128) -> list[TerrainTile]:
    """Split ``geomap``'s DSM into tiles of ``tile_cells`` cells a side (tiles with no valid triangle are left out)."""
    if isinstance(tile_cells, bool) or not isinstance(tile_cells, (int, np.integer)) or tile_cells < 1:
        raise InputError(f"tile_cells must be a positive int, got {tile_cells!r}")
    H, W = geomap.shape
    tiles = []
    for r0 in range(0, H - 1, tile_cells):
        r1 = min(r0 + tile_cells, H - 1)
        for c0 in range(0, W - 1, tile_cells):
            c1 = min(c0 + tile_cells, W - 1)
            tile = _make_tile(geomap, r0, r1, c0, c1)
            if tile is not None:
                tiles.append(tile)
    return tiles


def _make_tile(gm: GeoMap, r0: int, r1: int, c0: int, c1: int) -> TerrainTile | None:
    z = gm.dsm[r0 : r1 + 1, c0 : c1 + 1].astype(np.float64)
    valid = np.isfinite(z)
    tris = grid_triangles(valid)
    if len(tris) == 0:
        return None
    rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    x, y = gm.rc_to_xy(rr, cc)
    pts = np.stack([x, y, np.where(valid, z, 0.0)], axis=-1).reshape(-1, 3)
    used = pts[np.unique(tris)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    origin = (lo + hi) / 2
    H, W = gm.shape
    uv = np.stack([(cc + 0.5) / W, (rr + 0.5) / H], axis=-1).reshape(-1, 2)
    return TerrainTile(
        origin=origin,
        positions=(pts - origin).astype(np.float32),
        uv=uv.astype(np.float32),
        indices=tris.astype(np.uint32),
        lo=lo,
        hi=hi,
        rows=(r0, r1),
        cols=(c0, c1),
    )


def frustum_planes(camera: PinholeCamera, T_cw: np.ndarray, near: float, far: float) -> np.ndarray:
    """World-frame planes ``[6, 4]`` ``(n, d)`` with ``n . x + d >= 0`` inside the view frustum.

    The side planes pass through the outer pixel edges (``u = -0.5`` and ``u = W - 0.5``, same in v).
    """
    T_cw = np.asarray(T_cw, dtype=np.float64)
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    left = (-0.5 - camera.cx) / camera.fx
    right = (camera.width - 0.5 - camera.cx) / camera.fx
    top = (-0.5 - camera.cy) / camera.fy
    bottom = (camera.height - 0.5 - camera.cy) / camera.fy
    planes_c = np.array(
        [
            [1.0, 0.0, -left, 0.0],  # x/z >= left
            [-1.0, 0.0, right, 0.0],  # x/z <= right
            [0.0, 1.0, -top, 0.0],
            [0.0, -1.0, bottom, 0.0],
            [0.0, 0.0, 1.0, -near],  # z >= near
            [0.0, 0.0, -1.0, far],  # z <= far
        ]
    )
    n_c = planes_c[:, :3]
    n_w = n_c @ R  # (R^T n)^T
    d_w = planes_c[:, 3] + n_c @ t
    return np.concatenate([n_w, d_w[:, None]], axis=1)


def boxes_in_frustum(lo: np.ndarray, hi: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """AABBs ``lo, hi [B, 3]`` vs ``planes [P, 4]`` -> bool ``[B]``: False only for boxes surely outside.

    Conservative test: a box is culled when its corner farthest along a plane's normal is outside it.
    """
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    n, d = planes[:, :3], planes[:, 3]
    p = np.where(n[None] >= 0, hi[:, None, :], lo[:, None, :])  # [B, P, 3]
    return np.all(np.einsum("bpk,pk->bp", p, n) + d >= 0, axis=1)
