"""GeoMap: grid convention, bilinear heights, extent, validation, and the .npy + JSON round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavloc.errors import DataError, InputError
from uavloc.geometry import LocalFrame
from uavloc.map import GeoMap, TexturedMesh

FRAME = LocalFrame.from_deg(46.8, -92.0, 180.0)


def ramp_map(H=20, W=30, dx=2.0, dy=1.5, x0=100.0, y0=-50.0) -> GeoMap:
    r, c = np.mgrid[0:H, 0:W]
    x, y = x0 + c * dx, y0 - r * dy
    dsm = 0.3 * x - 0.2 * y + 7.0  # linear in ENU: bilinear interpolation is exact
    return GeoMap.from_arrays(FRAME, dsm, x0, y0, (dx, dy), np.zeros((H * 2, W * 2, 3), np.uint8))


def test_height_at_is_exact_on_a_plane_and_nan_outside():
    gm = ramp_map()
    rng = np.random.default_rng(0)
    x = rng.uniform(100, 100 + 29 * 2.0, 500)
    y = rng.uniform(-50 - 19 * 1.5, -50, 500)
    assert np.allclose(gm.height_at(x, y), 0.3 * x - 0.2 * y + 7.0, atol=1e-4)
    assert gm.height_at(100.0, -50.0) == pytest.approx(0.3 * 100 + 10 + 7, abs=1e-4)  # cell (0, 0) centre
    assert np.isnan(gm.height_at(99.9, -60.0)) and np.isnan(gm.height_at(120.0, -49.9))
    assert np.isnan(gm.height_at(np.nan, -60.0))


def test_nodata_does_not_leak_but_zero_weight_neighbours_are_ignored():
    gm = ramp_map()
    gm.dsm[5, 5] = np.nan
    x5, y5 = gm.rc_to_xy(5, 5)
    assert np.isnan(gm.height_at(x5 + 0.5, y5))  # inside a cell touching the NaN
    x4, y4 = gm.rc_to_xy(4, 4)
    assert np.isfinite(gm.height_at(x4, y4))  # exactly on a valid centre next to it
    assert np.isfinite(gm.height_at(x4 + 1.0, y4))  # on the grid line between (4,4) and (4,5)


def test_extent_and_ortho_footprint():
    gm = ramp_map()
    x_min, x_max, y_min, y_max = gm.extent()
    assert (x_min, x_max) == (99.0, 100.0 + 29.5 * 2.0)
    assert (y_min, y_max) == (-50.0 - 19.5 * 1.5, -50.0 + 0.75)
    assert gm.ortho_resolution_m() == pytest.approx((1.0, 0.75))
    r, c = gm.xy_to_rc(*gm.rc_to_xy(3.25, 7.5))
    assert (r, c) == pytest.approx((3.25, 7.5))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(dsm=np.zeros(5)), "dsm must be"),
        (dict(dsm=np.full((4, 4), np.nan)), "no valid cell"),
        (dict(resolution_m=(0.0, 1.0)), "resolution_m"),
        (dict(x0=np.nan), "x0"),
        (dict(ortho=np.zeros((4, 4, 3), np.float32)), "ortho must be uint8"),
        (dict(frame=(0.1, 0.2, 0.0)), "LocalFrame"),
    ],
)
def test_bad_arrays_are_one_line_input_errors(kwargs, match):
    args = dict(
        frame=FRAME,
        dsm=np.zeros((4, 4)),
        x0=0.0,
        y0=0.0,
        resolution_m=(1.0, 1.0),
        ortho=np.zeros((4, 4, 3), np.uint8),
    )
    args.update(kwargs)
    with pytest.raises(InputError, match=match) as exc:
        GeoMap(**args)
    assert "\n" not in str(exc.value)


def test_save_load_round_trip(tmp_path):
    gm = ramp_map()
    gm.dsm[2, 3] = np.nan
    box = TexturedMesh(
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 2.0]]) + [110, -60, 20],
        np.array([[0, 1, 2], [0, 2, 3]]),
        np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]),
        np.full((4, 4, 3), 9, np.uint8),
        instance_id=7,
        name="box",
    )
    coloured = TexturedMesh(box.vertices, box.faces, vertex_colors=np.full((4, 3), 50, np.uint8), name="c")
    gm.meshes = [box, coloured]
    gm.save(tmp_path / "m")
    manifest = json.loads((tmp_path / "m" / "manifest.json").read_text())
    assert manifest["format"] == "uavloc.geomap" and manifest["frame"]["lat0_deg"] == pytest.approx(46.8)
    back = GeoMap.load(tmp_path / "m")
    assert np.array_equal(back.dsm, gm.dsm, equal_nan=True) and np.array_equal(back.ortho, gm.ortho)
    assert (back.x0, back.y0, back.resolution_m, back.frame) == (gm.x0, gm.y0, gm.resolution_m, gm.frame)
    assert [m.name for m in back.meshes] == ["box", "c"] and back.meshes[0].instance_id == 7
    assert np.array_equal(back.meshes[0].uv, box.uv) and np.array_equal(
        back.meshes[1].vertex_colors, coloured.vertex_colors
    )


def test_load_refuses_missing_or_foreign_folders(tmp_path):
    with pytest.raises(DataError, match="not a saved GeoMap"):
        GeoMap.load(tmp_path)
    ramp_map().save(tmp_path / "m")
    path = tmp_path / "m" / "manifest.json"
    man = json.loads(path.read_text())
    path.write_text(json.dumps({**man, "format_version": 99}))
    with pytest.raises(DataError, match="format_version 99"):
        GeoMap.load(tmp_path / "m")
    path.write_text(json.dumps(man))
    np.save(tmp_path / "m" / "dsm.npy", np.zeros((3, 3), np.float32))
    with pytest.raises(DataError, match="manifest says"):
        GeoMap.load(tmp_path / "m")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(vertices=np.zeros((3, 2))), "vertices must be"),
        (dict(vertices=np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]])), "NaN"),
        (dict(faces=np.array([[0, 1, 3]])), "outside"),
        (dict(uv=None), "uv and texture go together"),
        (dict(instance_id=-1), "instance_id"),
        (dict(vertex_colors=np.zeros((3, 3), np.uint8)), "exactly one colour source"),
    ],
)
def test_textured_mesh_validation(kwargs, match):
    args = dict(
        vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]),
        faces=np.array([[0, 1, 2]]),
        uv=np.zeros((3, 2)),
        texture=np.zeros((2, 2, 3), np.uint8),
    )
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        TexturedMesh(**args)
