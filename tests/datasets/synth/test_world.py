"""Procedural regions: distinct and held-out regions, determinism, DSM/mesh/ortho agreement, texture detail."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import cv2
import numpy as np
import pytest

from datasets.synth.world.layout import building_ids, building_local, roof_height
from datasets.synth.world.plan import plan_region
from datasets.synth.world.region import generate_region, load_region, save_region
from datasets.synth.world.regions import (
    ALL_REGIONS,
    PRESETS,
    TEST_REGIONS,
    TRAIN_REGIONS,
    region_names,
    region_spec,
)
from datasets.synth.world.surface import building_bases
from uavloc.errors import ConfigError, DataError

from .helpers import TINY_WORLD, tiny_town_spec


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_regions_are_many_distinct_and_test_regions_are_held_out():
    assert len(TRAIN_REGIONS) >= 12 and len(TEST_REGIONS) == 6
    names = [r.name for r in ALL_REGIONS]
    assert len(set(names)) == len(names)
    assert not {r.name for r in TRAIN_REGIONS} & {r.name for r in TEST_REGIONS}
    assert region_names("synthcity6-test") == list(PRESETS["synthcity6-test"])
    assert region_names("tuscany, jutland") == ["tuscany", "jutland"]
    with pytest.raises(ConfigError, match="unknown region 'atlantis'"):
        region_spec("atlantis")
    # distinct character: plans differ in layout and anchors differ in WGS84
    plans = [plan_region(r.with_size((512, 512)), 0) for r in TRAIN_REGIONS[:12]]
    sig = {(len(p.buildings), len(p.roads), round(p.datum, 3), len(p.rivers)) for p in plans}
    assert len(sig) >= 10
    assert len({(r.lat0_deg, r.lon0_deg) for r in ALL_REGIONS}) == len(ALL_REGIONS)


def test_same_seed_same_bytes_other_seed_other_region(tiny_region, tmp_path):
    again = generate_region(tiny_town_spec(), 1, replace(TINY_WORLD, size_m=None))
    a = (
        tiny_region.dsm,
        tiny_region.ortho,
        tiny_region.emission,
        tiny_region.meshes.vertices,
        tiny_region.meshes.texture_day,
    )
    b = (again.dsm, again.ortho, again.emission, again.meshes.vertices, again.meshes.texture_day)
    assert _digest(*a) == _digest(*b)
    other = generate_region(tiny_town_spec(), 2, replace(TINY_WORLD, size_m=None))
    assert _digest(other.dsm) != _digest(tiny_region.dsm)
    # saved folders are byte-identical too
    save_region(tiny_region, tmp_path / "a")
    save_region(again, tmp_path / "b")
    for f in sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file()):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_buildings_are_boxes_burned_into_the_dsm(tiny_region):
    r = tiny_region
    b, g = r.plan.buildings, r.dsm_grid
    assert len(b) > 10 and r.meshes is not None
    bases = building_bases(r.plan, r.ground, g)
    ids = building_ids(r.plan, g, shrink_m=g.res)
    flat, k, _, v = building_local(r.plan, ids, g)
    assert np.allclose(r.dsm.ravel()[flat], bases[k] + roof_height(r.plan, k, v), atol=1e-3)
    # height queries at the centres of big buildings give their roofs
    big = np.minimum(b.sx, b.sy) > 5 * g.res
    gm = r.geomap()
    top = bases + b.height + b.ridge
    assert np.allclose(gm.height_at(b.cx[big], b.cy[big]), top[big], atol=0.05)
    # every building has mesh vertices at its base and at its roof (lifted above the burned one)
    V = r.meshes.vertices
    lift = TINY_WORLD.mesh.roof_lift_m
    for i in np.nonzero(big)[0][:20]:
        near = np.hypot(V[:, 0] - b.cx[i], V[:, 1] - b.cy[i]) <= 0.5 * np.hypot(b.sx[i], b.sy[i]) + 1e-6
        assert np.isclose(V[near, 2].min(), bases[i]) and np.isclose(V[near, 2].max(), top[i] + lift)
    assert len(gm.meshes) == 1 and gm.meshes[0].textured


def test_forest_canopy_and_water_in_the_dsm(tiny_region):
    r = tiny_region
    above = r.dsm - r.ground
    assert np.percentile(above, 99.5) > 6.0  # trees (and buildings) stand on the terrain
    assert r.tree_count > 50
    if r.plan.rivers:
        from datasets.synth.world.layout import water

        wf = water(r.plan, r.dsm_grid)
        if wf.mask.any():
            assert np.median(r.ground[wf.mask]) < np.median(r.ground[~wf.mask])  # carved beds


def test_orthophoto_has_fine_detail(tiny_region):
    grey = cv2.cvtColor(tiny_region.ortho, cv2.COLOR_RGB2GRAY).astype(np.float32)
    lap = np.abs(cv2.Laplacian(grey, cv2.CV_32F))
    assert lap.mean() > 3.0  # not flat colours
    tiles = grey[: grey.shape[0] // 32 * 32, : grey.shape[1] // 32 * 32].reshape(
        grey.shape[0] // 32, 32, -1, 32
    )
    local_std = tiles.std(axis=(1, 3))
    assert np.mean(local_std > 4.0) > 0.8  # texture almost everywhere
    orb = cv2.ORB_create(500)
    assert len(orb.detect(grey.astype(np.uint8), None)) > 200  # corners a matcher can use
    assert tiny_region.emission.max() > 200 and tiny_region.emission.mean() < 40  # lights in the dark


def test_saved_region_round_trip_and_errors(tiny_region, tmp_path):
    folder = save_region(tiny_region, tmp_path / "r")
    saved = load_region(folder)
    assert saved.name == tiny_region.name
    assert np.array_equal(saved.day.dsm, tiny_region.dsm)
    assert saved.night.ortho.shape == tiny_region.ortho.shape
    z = saved.ground_z(np.array([0.0]), np.array([0.0]))
    assert np.isfinite(z).all()
    assert len(saved.roads()) == len(tiny_region.plan.roads)
    (folder / "world.json").write_text("{}", encoding="utf-8")
    with pytest.raises(DataError, match="format"):
        load_region(folder)
    with pytest.raises(DataError, match="no world.json"):
        load_region(tmp_path / "nothing")


def test_airfield_runway_is_flat_and_marked():
    spec = replace(region_spec("airfield_temperate"), size_m=(1536.0, 512.0), towns=0, farmsteads=0)
    r = generate_region(spec, 0, replace(TINY_WORLD, size_m=None, ortho=replace(TINY_WORLD.ortho, res_m=1.0)))
    rw = r.plan.runway
    assert rw is not None and rw.designation in {f"{n:02d}" for n in range(1, 37)}
    a = np.linspace(50, rw.length - 50, 40)
    pts = np.stack([rw.point(x) for x in a])
    z = r.dsm_grid.sample(r.dsm, pts)
    assert np.ptp(z) < 0.05 and abs(np.mean(z) - rw.elevation) < 0.05
    # threshold bars are white on dark asphalt in the orthophoto
    bar = r.ortho_grid.sample(r.ortho.astype(np.float32), rw.point(20.0, 3.6 / 2 + 0.9)[None])[0]
    gap = r.ortho_grid.sample(r.ortho.astype(np.float32), rw.point(120.0, 5.0)[None])[0]  # plain asphalt
    assert bar.mean() > gap.mean() + 60


def test_origin_is_configurable():
    cfg = replace(TINY_WORLD, size_m=(256.0, 256.0), origin_deg=(-33.9, 151.2, 25.0))
    r = generate_region("jutland", 0, cfg)
    assert np.isclose(np.degrees(r.frame.lat0), -33.9) and np.isclose(np.degrees(r.frame.lon0), 151.2)
    assert r.world_info()["origin"] == {"lat0_deg": -33.9, "lon0_deg": 151.2, "h0": 25.0}
