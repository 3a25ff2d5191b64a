"""Mesh maps through trimesh: textured OBJ, y-up glTF, vertex-coloured PLY, projected CRS, bad files;
the DSM/orthophoto rasterised from the mesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame
from uavloc.map import load_mesh_map, read_meshes

FRAME = LocalFrame.from_deg(46.84, -91.99, 150.0)
RED, BLUE = (220, 30, 30), (30, 30, 220)


def ground_and_box():
    """A 40 m ground square at z = 0 and a 10 x 10 x 8 m box centred at (5, 5): vertices, faces, per-vertex part."""
    g = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0.0]])
    box = trimesh.creation.box(extents=(10, 10, 8))
    bv = np.asarray(box.vertices) + [5, 5, 4]
    verts = np.concatenate([g, bv])
    faces = np.concatenate([[[0, 1, 2], [0, 2, 3]], np.asarray(box.faces) + 4])
    part = np.r_[np.zeros(4), np.ones(len(bv))]
    return verts, faces, part


def textured(verts, faces, part):
    atlas = Image.fromarray(np.array([[RED, BLUE]], np.uint8))  # texel centres at u = 0.25 (red), 0.75 (blue)
    uv = np.stack([np.where(part == 1, 0.25, 0.75), np.full(len(verts), 0.5)], -1)
    return trimesh.Trimesh(
        verts, faces, visual=trimesh.visual.TextureVisuals(uv=uv, image=atlas), process=False
    )


def check_map(gm, res=0.5):
    assert not gm.render_dsm and gm.meshes
    assert gm.height_at(5.0, 5.0) == pytest.approx(8.0, abs=1e-6)
    assert gm.height_at(-15.0, -12.0) == pytest.approx(0.0, abs=1e-6)
    r, c = (int(round(v)) for v in gm.xy_to_rc(5.0, 5.0))
    r2, c2 = (int(round(v)) for v in gm.xy_to_rc(-15.0, -12.0))
    return gm.ortho[r, c], gm.ortho[r2, c2]


def test_textured_obj(tmp_path):
    textured(*ground_and_box()).export(tmp_path / "m.obj")
    gm = load_mesh_map(tmp_path / "m.obj", FRAME, resolution_m=0.5)
    top, ground = check_map(gm)
    assert np.abs(top.astype(int) - RED).max() <= 2 and np.abs(ground.astype(int) - BLUE).max() <= 2
    assert gm.meshes[0].textured and gm.meshes[0].uv[:, 1].max() == pytest.approx(0.5)


def test_y_up_gltf(tmp_path):
    verts, faces, part = ground_and_box()
    yup = verts[:, [0, 2, 1]] * [1, 1, -1]  # (x, y, z) -> (x, z, -y): glTF's y-up axes
    textured(yup, faces, part).export(tmp_path / "m.glb")
    top, ground = check_map(load_mesh_map(tmp_path / "m.glb", FRAME, up="y"))
    assert np.abs(top.astype(int) - RED).max() <= 2
    wrong = load_mesh_map(tmp_path / "m.glb", FRAME)  # read as z-up: the ground stands on its edge
    assert np.nanmax(wrong.dsm) == pytest.approx(0.0) and np.isnan(wrong.height_at(-15.0, -12.0))


def test_vertex_coloured_ply(tmp_path):
    verts, faces, part = ground_and_box()
    colours = np.where(part[:, None] == 1, RED, BLUE).astype(np.uint8)
    trimesh.Trimesh(verts, faces, vertex_colors=colours, process=False).export(tmp_path / "m.ply")
    gm = load_mesh_map(tmp_path / "m.ply", FRAME)
    top, ground = check_map(gm)
    assert tuple(top) == RED and tuple(ground) == BLUE
    assert gm.meshes[0].vertex_colors is not None


def test_projected_crs_with_offset(tmp_path):
    from rasterio.warp import transform

    verts, faces, part = ground_and_box()
    e0, n0 = 577000.0, 5187500.0  # ODM-style: UTM 15N minus an offset
    textured(verts, faces, part).export(tmp_path / "m.obj")
    gm = load_mesh_map(tmp_path / "m.obj", FRAME, crs="EPSG:32615", offset=(e0, n0, 160.0))
    (m,) = read_meshes(tmp_path / "m.obj")
    lon, lat = transform("EPSG:32615", "EPSG:4326", m.vertices[:, 0] + e0, m.vertices[:, 1] + n0)
    expect = FRAME.to_enu_deg(np.asarray(lat), np.asarray(lon), m.vertices[:, 2] + 160.0)
    assert np.allclose(gm.meshes[0].vertices, expect, atol=1e-6)
    assert np.nanmax(gm.dsm) == pytest.approx(8.0 + 10.0, abs=0.05)  # box top at 168 m, h0 = 150


def test_bad_mesh_files(tmp_path):
    with pytest.raises(DataError, match="not found"):
        load_mesh_map(tmp_path / "none.obj", FRAME)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(DataError, match="mesh file") as exc:
        load_mesh_map(tmp_path / "bad.ply", FRAME)
    assert "\n" not in str(exc.value)
