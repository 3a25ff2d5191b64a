"""Terrain tiles of a GeoMap with levels of detail, in numpy (no GL).

A tile is a block of ``tile_cells x tile_cells`` DSM cells triangulated between cell centres (two
triangles per cell, diagonal from the north-east to the south-west corner); neighbouring tiles
share their border vertices, so at full resolution the surface has no cracks. Vertex positions are
float32 offsets from the tile's float64 ``origin`` (its centre), so a renderer can compose
``T_cw @ translate(origin)`` in float64 and keep float32 error at the micrometre level. Triangles
touching a NaN cell are dropped.

Levels of detail (geomipmapping): level ``k`` uses every ``2**k``-th vertex of the same vertex
buffer, with its own index list and ``error_m``, the largest height difference between the coarse
and the full-resolution surface over the tile (``inf`` when the level would drop drawn cells next
to nodata). A renderer picks per tile the coarsest level whose error projects below a pixel bound,
and draws the level's ``skirt`` (vertical strips hanging from interior tile borders, as deep as the
largest error of the tile and its neighbours) to hide cracks between tiles at different levels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .frustum import box_distance, boxes_in_frustum, frustum_planes
from .geomap import GeoMap

__all__ = [
    "TerrainTile", "TileLevel", "terrain_tiles", "grid_triangles", "frustum_planes", "boxes_in_frustum",
    "box_distance",
]  # fmt: skip


@dataclass(eq=False)
class TileLevel:
    """One level of detail: ``step`` (vertex stride), surface ``indices`` and ``skirt`` uint32 ``[m, 3]``."""

    step: int
    indices: np.ndarray
    skirt: np.ndarray
    error_m: float


@dataclass(eq=False)
class TerrainTile:
    """One tile: ``positions`` float32 ``[n, 3]`` relative to ``origin`` (the grid, then skirt bottoms),
    ``uv`` float32 ``[n, 2]`` into the map's orthophoto, full-resolution ``indices`` uint32 ``[m, 3]``,
    world AABB ``lo, hi`` (float64), the DSM vertex window ``rows, cols`` (inclusive), ``levels``."""

    origin: np.ndarray
    positions: np.ndarray
    uv: np.ndarray
    indices: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rows: tuple[int, int]
    cols: tuple[int, int]
    levels: list[TileLevel] = field(default_factory=list)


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


def _samples(n: int, step: int) -> np.ndarray:
    """Vertex positions ``0, step, 2 step, ...`` and always the last one ``n - 1``."""
    return np.unique(np.append(np.arange(0, n, step), n - 1))


def _coarse_level(z: np.ndarray, valid: np.ndarray, step: int) -> tuple[np.ndarray, float]:
    """Triangles of the level with vertex stride ``step`` and its max height error over the tile."""
    nr, nc = z.shape
    sr, sc = _samples(nr, step), _samples(nc, step)
    # a coarse block is drawn only when every fine vertex inside it is valid (integral image of NaNs)
    bad = np.pad(np.cumsum(np.cumsum(~valid, 0), 1), ((1, 0), (1, 0)))
    r0, r1, c0, c1 = sr[:-1, None], sr[1:, None] + 1, sc[None, :-1], sc[None, 1:] + 1
    block_ok = (bad[r1, c1] - bad[r0, c1] - bad[r1, c0] + bad[r0, c0]) == 0
    # the level must keep every drawn full-resolution cell: a cell is drawn when a triangle of it is valid
    v = valid
    cell_drawn = (v[:-1, :-1] & v[1:, :-1] & v[:-1, 1:]) | (v[:-1, 1:] & v[1:, :-1] & v[1:, 1:])
    ai = np.minimum(np.searchsorted(sr, np.arange(nr - 1), side="right") - 1, len(sr) - 2)
    bj = np.minimum(np.searchsorted(sc, np.arange(nc - 1), side="right") - 1, len(sc) - 2)
    if np.any(cell_drawn & ~block_ok[ai[:, None], bj[None, :]]):
        error = np.inf
    else:
        error = _interp_error(z, valid, sr, sc, block_ok)
    idx = np.arange(nr * nc).reshape(nr, nc)
    q = idx[np.ix_(sr, sc)]
    a, b, c, d = q[:-1, :-1][block_ok], q[:-1, 1:][block_ok], q[1:, :-1][block_ok], q[1:, 1:][block_ok]
    tris = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    return tris, error


def _interp_error(z, valid, sr, sc, block_ok) -> float:
    """Max |coarse surface - fine vertex height| over fine vertices inside drawn coarse blocks."""
    nr, nc = z.shape
    i, j = np.arange(nr), np.arange(nc)
    a = np.clip(np.searchsorted(sr, i, side="right") - 1, 0, len(sr) - 2)
    b = np.clip(np.searchsorted(sc, j, side="right") - 1, 0, len(sc) - 2)
    fr = ((i - sr[a]) / (sr[a + 1] - sr[a]))[:, None]
    fc = ((j - sc[b]) / (sc[b + 1] - sc[b]))[None, :]
    A, B = a[:, None], b[None, :]
    z_nw, z_ne = z[sr[A], sc[B]], z[sr[A], sc[B + 1]]
    z_sw, z_se = z[sr[A + 1], sc[B]], z[sr[A + 1], sc[B + 1]]
    upper = fr + fc <= 1  # triangle (NW, SW, NE); else (NE, SW, SE): the NE-SW diagonal
    zc = np.where(
        upper,
        z_nw + fr * (z_sw - z_nw) + fc * (z_ne - z_nw),
        z_se + (1 - fr) * (z_ne - z_se) + (1 - fc) * (z_sw - z_se),
    )
    inside = block_ok[A, B] & valid
    return float(np.max(np.abs(zc - z)[inside])) if np.any(inside) else 0.0


def _skirt(nr: int, nc: int, valid: np.ndarray, step: int, borders: dict[str, bool]) -> np.ndarray:
    """Skirt triangles of one level along the interior ``borders`` (bottom vertices follow the grid)."""
    idx = np.arange(nr * nc).reshape(nr, nc)
    base = nr * nc
    lines = {
        "north": (idx[0, :], base + np.arange(nc), _samples(nc, step)),
        "south": (idx[-1, :], base + nc + np.arange(nc), _samples(nc, step)),
        "west": (idx[:, 0], base + 2 * nc + np.arange(nr), _samples(nr, step)),
        "east": (idx[:, -1], base + 2 * nc + nr + np.arange(nr), _samples(nr, step)),
    }
    out = []
    flat_valid = valid.ravel()
    for name, (top, bottom, s) in lines.items():
        if not borders[name]:
            continue
        t0, t1, b0, b1 = top[s[:-1]], top[s[1:]], bottom[s[:-1]], bottom[s[1:]]
        ok = flat_valid[t0] & flat_valid[t1]
        out.append(np.stack([t0, t1, b0], 1)[ok])
        out.append(np.stack([t1, b1, b0], 1)[ok])
    return np.concatenate(out) if out else np.zeros((0, 3), np.int64)


def terrain_tiles(geomap: GeoMap, tile_cells: int = 128, max_level: int | None = None) -> list[TerrainTile]:
    """Split ``geomap``'s DSM into tiles of ``tile_cells`` cells a side, each with its levels of detail
    (strides 1, 2, 4, ... up to ``tile_cells / 8`` unless ``max_level`` says otherwise); tiles with no
    valid triangle are left out."""
    if isinstance(tile_cells, bool) or not isinstance(tile_cells, (int, np.integer)) or tile_cells < 1:
        raise InputError(f"tile_cells must be a positive int, got {tile_cells!r}")
    if max_level is None:
        max_level = max(0, int(np.log2(max(tile_cells, 1))) - 3)
    H, W = geomap.shape
    grid = {}
    for r0 in range(0, H - 1, tile_cells):
        r1 = min(r0 + tile_cells, H - 1)
        for c0 in range(0, W - 1, tile_cells):
            c1 = min(c0 + tile_cells, W - 1)
            built = _make_tile(geomap, r0, r1, c0, c1, max_level)
            if built is not None:
                grid[(r0 // tile_cells, c0 // tile_cells)] = built
    _hang_skirts(grid, geomap)
    return [tile for tile, _ in grid.values()]


def _make_tile(
    gm: GeoMap, r0: int, r1: int, c0: int, c1: int, max_level: int
) -> tuple[TerrainTile, int] | None:
    """The tile over DSM vertices ``[r0, r1] x [c0, c1]`` with absolute float64 positions (made relative by
    :func:`_hang_skirts`) and its number of grid vertices (the skirt bottoms follow them)."""
    z = gm.dsm[r0 : r1 + 1, c0 : c1 + 1].astype(np.float64)
    valid = np.isfinite(z)
    tris = grid_triangles(valid)
    if len(tris) == 0:
        return None
    nr, nc = z.shape
    H, W = gm.shape
    borders = {"north": r0 > 0, "south": r1 < H - 1, "west": c0 > 0, "east": c1 < W - 1}
    levels = [TileLevel(1, tris.astype(np.uint32), _skirt(nr, nc, valid, 1, borders).astype(np.uint32), 0.0)]
    for k in range(1, max_level + 1):
        step = 2**k
        if step >= max(nr, nc):
            break
        coarse, err = _coarse_level(z, valid, step)
        levels.append(
            TileLevel(
                step, coarse.astype(np.uint32), _skirt(nr, nc, valid, step, borders).astype(np.uint32), err
            )
        )
    rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    x, y = gm.rc_to_xy(rr, cc)
    pts = np.stack([x, y, np.where(valid, z, 0.0)], axis=-1).reshape(-1, 3)
    uv = np.stack([(cc + 0.5) / W, (rr + 0.5) / H], axis=-1).reshape(-1, 2)
    # skirt bottoms (filled in by _hang_skirts): north row, south row, west column, east column
    border_ids = np.concatenate(
        [np.arange(nc), (nr - 1) * nc + np.arange(nc), np.arange(nr) * nc, np.arange(nr) * nc + nc - 1]
    )
    pts = np.concatenate([pts, pts[border_ids]])
    uv = np.concatenate([uv, uv[border_ids]])
    used = pts[np.unique(tris)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    origin = (lo + hi) / 2
    tile = TerrainTile(
        origin, pts, uv.astype(np.float32), levels[0].indices, lo, hi, (r0, r1), (c0, c1), levels
    )
    return tile, nr * nc


def _hang_skirts(grid: dict, gm: GeoMap) -> None:
    """Lower the skirt vertices by the largest finite level error of each tile and its neighbours."""

    def err(t: TerrainTile) -> float:
        e = [lv.error_m for lv in t.levels if np.isfinite(lv.error_m)]
        return max(e) if e else 0.0

    errs = {k: err(t) for k, (t, _) in grid.items()}
    for (i, j), (t, n_grid) in grid.items():
        depth = max(errs.get((i + di, j + dj), 0.0) for di in (-1, 0, 1) for dj in (-1, 0, 1))
        depth = 1.1 * depth + 0.01 * max(gm.resolution_m)
        pts = np.asarray(t.positions, dtype=np.float64)
        pts[n_grid:, 2] -= depth
        t.lo = t.lo - [0.0, 0.0, depth]
        t.positions = (pts - t.origin).astype(np.float32)
