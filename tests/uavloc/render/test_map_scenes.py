"""Scenes built from maps: a DSM with true-3D buildings, and a mesh-only map read from a file."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.map import GeoMap, TexturedMesh, load_mesh_map
from uavloc.render import Scene

from .reference import look_at

FRAME = LocalFrame.from_deg(47.0, 8.0, 400.0)


def box(centre, size, instance_id):
    b = trimesh.creation.box(extents=size)
    v = np.asarray(b.vertices) + centre
    uv = (v[:, :2] - v[:, :2].min(0)) / np.ptp(v[:, :2], axis=0)
    tex = np.full((8, 8, 3), (200, 180, 40), np.uint8)
    return TexturedMesh(
        v, np.asarray(b.faces), uv, tex, instance_id=instance_id, name=f"building {instance_id}"
    )


def test_buildings_on_a_dsm(renderer):
    gm = GeoMap.from_arrays(FRAME, np.zeros((101, 101)), -100.0, 100.0, 2.0)
    gm.meshes = [
        box((20.0, -30.0, 10.0), (16.0, 12.0, 20.0), 3),
        box((-40.0, 25.0, 6.0), (10.0, 10.0, 12.0), 4),
    ]
    scene = Scene.from_geomap(gm, tile_cells=50)
    cam = PinholeCamera(96, 96, 160.0, 160.0, 47.5, 47.5)
    T_cw = look_at((0.0, 0.0, 300.0), (0.0, 0.001, 0.0), up=(0.0, 1.0, 0.0))
    out = renderer.render(scene, cam, T_cw, ids=True)
    for (x, y, top), iid in (((20.0, -30.0, 20.0), 3), ((-40.0, 25.0, 12.0), 4)):
        uv, _ = cam.project((T_cw[:3, :3] @ [x, y, top] + T_cw[:3, 3])[None])
        u, v = np.rint(uv[0]).astype(int)
        assert out.ids[v, u] == iid and out.depth[v, u] == pytest.approx(300.0 - top, abs=1e-3)
        assert tuple(out.rgb[v, u]) == (200, 180, 40)
    ground = out.ids == 0
    assert ground.mean() > 0.9 and np.allclose(out.depth[ground], 300.0, atol=1e-3)


def test_mesh_only_map_renders_its_mesh_not_a_dsm_copy(renderer, tmp_path):
    g = np.array([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0.0]])
    b = trimesh.creation.box(extents=(10, 10, 8))
    verts = np.concatenate([g, np.asarray(b.vertices) + [5, 5, 4]])
    faces = np.concatenate([[[0, 1, 2], [0, 2, 3]], np.asarray(b.faces) + 4])
    colours = np.tile(np.uint8([90, 140, 60]), (len(verts), 1))
    trimesh.Trimesh(verts, faces, vertex_colors=colours, process=False).export(tmp_path / "m.ply")
    gm = load_mesh_map(tmp_path / "m.ply", FRAME, resolution_m=1.0, instance_id=2)
    scene = Scene.from_geomap(gm)
    assert len(scene) == 1  # the mesh only: its rasterised DSM serves height look-ups
    cam = PinholeCamera(64, 64, 150.0, 150.0, 31.5, 31.5)
    T_cw = look_at((0.0, 0.0, 100.0), (0.0, 0.001, 0.0), up=(0.0, 1.0, 0.0))
    out = renderer.render(scene, cam, T_cw, ids=True)
    assert set(np.unique(out.ids)) == {2}
    uv, _ = cam.project((T_cw[:3, :3] @ [5.0, 5.0, 8.0] + T_cw[:3, 3])[None])
    u, v = np.rint(uv[0]).astype(int)
    assert out.depth[v, u] == pytest.approx(100.0 - gm.height_at(5.0, 5.0), abs=1e-3)
