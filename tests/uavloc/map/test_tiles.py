"""Terrain tiles (exact vertices, shared borders, NaN cells dropped) and frustum culling."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.geometry import LocalFrame, PinholeCamera, transform_points
from uavloc.map import GeoMap, boxes_in_frustum, frustum_planes, grid_triangles, terrain_tiles

FRAME = LocalFrame.from_deg(10.0, 20.0, 0.0)


def test_tiles_reproduce_the_grid_and_share_borders():
    rng = np.random.default_rng(1)
    dsm = rng.normal(50, 5, (70, 45))
    dsm[10:13, 20:25] = np.nan
    gm = GeoMap.from_arrays(FRAME, dsm, 3000.0, -2000.0, (0.5, 0.7))
    tiles = terrain_tiles(gm, tile_cells=16)
    n_tri = sum(len(t.indices) for t in tiles)
    assert n_tri == len(grid_triangles(np.isfinite(gm.dsm)))  # every valid triangle once
    for t in tiles:
        (r0, r1), (c0, c1) = t.rows, t.cols
        rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
        x, y = gm.rc_to_xy(rr, cc)
        world = t.origin + t.positions.astype(np.float64)
        used = np.unique(t.indices)
        expect = np.stack([x, y, gm.dsm[rr, cc]], -1).reshape(-1, 3)
        assert np.abs(world[used] - expect[used]).max() < 1e-4  # float32 offsets from a float64 origin
        assert np.all(t.lo <= world[used].min(0) + 1e-4) and np.all(t.hi >= world[used].max(0) - 1e-4)
        assert np.all(np.isfinite(gm.dsm[rr, cc].ravel()[t.indices]))
    # neighbours share their border vertex rows/cols
    starts = sorted({t.rows[0] for t in tiles})
    ends = sorted({t.rows[1] for t in tiles})
    assert starts[1:] == ends[:-1]


def test_frustum_planes_agree_with_projection():
    cam = PinholeCamera(64, 48, 50.0, 55.0, 30.2, 20.7)
    rng = np.random.default_rng(2)
    angles = rng.normal(size=3)
    from uavloc.geometry import make_pose, so3_exp

    T_cw = make_pose(so3_exp(angles), rng.normal(size=3) * 100)
    p_w = rng.uniform(-400, 400, (20000, 3))
    planes = frustum_planes(cam, T_cw, 1.0, 300.0)
    inside = np.all(p_w @ planes[:, :3].T + planes[:, 3] >= 0, axis=1)
    p_c = transform_points(T_cw, p_w)
    uv, valid = cam.project(p_c)
    expect = valid & cam.in_image(uv) & (p_c[:, 2] >= 1.0) & (p_c[:, 2] <= 300.0)
    assert np.array_equal(inside, expect) and expect.sum() > 50


def test_box_culling_is_conservative():
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5)
    T_cw = np.eye(4)
    planes = frustum_planes(cam, T_cw, 1.0, 100.0)
    rng = np.random.default_rng(3)
    lo = rng.uniform(-150, 150, (3000, 3))
    hi = lo + rng.uniform(0, 30, (3000, 3))
    keep = boxes_in_frustum(lo, hi, planes)
    # any box holding a sample point that is visible must be kept
    pts = lo[:, None] + rng.uniform(0, 1, (3000, 50, 3)) * (hi - lo)[:, None]
    vis = np.all(pts @ planes[:, :3].T + planes[:, 3] >= 0, axis=-1).any(axis=1)
    assert np.all(keep[vis]) and not np.all(keep)


def test_bad_tile_size():
    gm = GeoMap.from_arrays(FRAME, np.zeros((4, 4)), 0, 0, 1.0)
    with pytest.raises(ValueError, match="tile_cells"):
        terrain_tiles(gm, 0)


def _coarse_height(tile, level, world_xy):
    """Brute force: height of the level's triangles at points (the reference for ``error_m``)."""
    pts = tile.origin + tile.positions.astype(np.float64)
    tri = pts[level.indices.astype(int)]  # [m, 3, 3]
    out = np.full(len(world_xy), np.nan)
    for k, (x, y) in enumerate(world_xy):
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        l1 = ((x - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (y - a[:, 1])) / det
        l2 = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
        if inside.any():
            i = np.flatnonzero(inside)[0]
            out[k] = a[i, 2] + l1[i] * (b[i, 2] - a[i, 2]) + l2[i] * (c[i, 2] - a[i, 2])
    return out


def test_levels_of_detail_error_is_the_true_max_height_difference():
    rng = np.random.default_rng(4)
    gm = GeoMap.from_arrays(FRAME, rng.normal(0, 1, (41, 41)).cumsum(0).cumsum(1) * 0.1, 0.0, 0.0, 1.0)
    tiles = terrain_tiles(gm, tile_cells=16, max_level=3)
    t = tiles[0]
    assert [lv.step for lv in t.levels] == [1, 2, 4, 8]
    (r0, r1), (c0, c1) = t.rows, t.cols
    rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    x, y = gm.rc_to_xy(rr.ravel(), cc.ravel())
    fine = gm.dsm[rr, cc].ravel().astype(np.float64)
    for lv in t.levels:
        used = np.unique(lv.indices) if len(lv.indices) else []
        assert all((i // 17) % lv.step == 0 or i // 17 == 16 for i in used)  # only sampled vertices
        coarse = _coarse_height(t, lv, np.stack([x, y], 1))
        assert lv.error_m == pytest.approx(np.nanmax(np.abs(coarse - fine)), abs=1e-4)
    assert t.levels[0].error_m == 0 and t.levels[3].error_m > t.levels[1].error_m > 0


def test_planar_terrain_loses_nothing_and_nodata_forbids_coarsening():
    r, c = np.mgrid[0:33, 0:33]
    ramp = GeoMap.from_arrays(FRAME, 0.3 * c - 0.7 * r, 0.0, 0.0, 2.0)
    for t in terrain_tiles(ramp, tile_cells=16):
        assert all(lv.error_m < 1e-5 for lv in t.levels)  # float32 heights
    holed = ramp.dsm.copy()
    holed[5, 5] = np.nan
    t = terrain_tiles(GeoMap.from_arrays(FRAME, holed, 0.0, 0.0, 2.0), tile_cells=16)[0]
    assert t.levels[0].error_m == 0 and all(np.isinf(lv.error_m) for lv in t.levels[1:])


def test_skirts_hang_from_interior_borders_only():
    rng = np.random.default_rng(5)
    gm = GeoMap.from_arrays(FRAME, rng.normal(0, 2, (33, 33)), 0.0, 0.0, 1.0)
    tiles = terrain_tiles(gm, tile_cells=16, max_level=2)
    assert len(tiles) == 4
    worst = max(lv.error_m for t in tiles for lv in t.levels)
    for t in tiles:
        n_grid = 17 * 17
        pts = t.origin + t.positions.astype(np.float64)
        drop = (
            pts[n_grid:, 2]
            - pts[
                np.concatenate(
                    [np.arange(17), 16 * 17 + np.arange(17), np.arange(17) * 17, np.arange(17) * 17 + 16]
                ),
                2,
            ]
        )
        assert np.allclose(drop, drop[0]) and -drop[0] >= worst  # 2x2 tiles: every tile neighbours all others
        for lv in t.levels:
            assert len(lv.skirt) == 2 * 2 * (16 // lv.step)  # two interior borders, two triangles per segment
