"""The moderngl renderer against the numpy reference rasteriser and closed-form geometry."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.map import GeoMap, TexturedMesh
from uavloc.render import Scene

from .reference import interior, look_at, reference_render, sample_bilinear

FRAME = LocalFrame.from_deg(47.0, 8.0, 400.0)


def plane_map(height: float, x0: float, y0: float, n: int = 257, res: float = 2.0, seed: int = 0) -> GeoMap:
    rng = np.random.default_rng(seed)
    ortho = rng.integers(0, 256, (n, n, 3), dtype=np.uint8)
    return GeoMap.from_arrays(FRAME, np.full((n, n), height), x0, y0, res, ortho)


def plane_depth(camera: PinholeCamera, T_cw: np.ndarray, height: float) -> np.ndarray:
    """Closed-form camera z of the plane ``z = height`` at every pixel centre."""
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    c = -R.T @ t
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    d_c = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)], -1)
    d_w = d_c @ R  # R^T d_c per pixel
    return (height - c[2]) / d_w[..., 2]


@pytest.mark.parametrize(
    "centre, target",
    [
        ((5050.0, -3060.0, 312.0), (5051.0, -3059.0, 0.0)),  # near nadir, 300 m, 6 km from the origin
        ((5100.0, -3550.0, 450.0), (5350.0, -3250.0, 12.0)),  # oblique, 450-800 m range
    ],
)
def test_flat_plane_depth_sub_millimetre(renderer, centre, target):
    height = 12.0
    gm = plane_map(height, x0=4800.0, y0=-2800.0, n=513)  # 1 km square, 6 km from the ENU origin
    cam = PinholeCamera(96, 72, 100.0, 104.0, 50.3, 33.7)
    T_cw = look_at(centre, target)
    out = renderer.render(Scene.from_geomap(gm, tile_cells=64), cam, T_cw)
    expect = plane_depth(cam, T_cw, height)
    drawn = out.depth > 0
    assert drawn.mean() > 0.95
    assert expect[drawn].max() > (700 if centre[2] > 400 else 300)
    err = np.abs(out.depth[drawn] - expect[drawn])
    assert err.max() < 1e-3, f"max depth error {err.max() * 1000:.3f} mm at {expect[drawn].max():.0f} m"


def random_meshes(rng, n: int = 12) -> list[TexturedMesh]:
    meshes = []
    for i in range(n):
        centre = rng.uniform([-30, -30, 40], [30, 30, 90])
        verts = centre + rng.normal(scale=12.0, size=(3, 3))
        col = rng.integers(0, 256, (3, 3), dtype=np.uint8)
        meshes.append(TexturedMesh(verts, np.array([[0, 1, 2]]), instance_id=i + 1, vertex_colors=col))
    return meshes


def test_random_meshes_match_reference(renderer):
    rng = np.random.default_rng(3)
    meshes = random_meshes(rng)
    scene = Scene()
    for m in meshes:
        scene.add_mesh(m)
    cam = PinholeCamera(80, 60, 70.0, 66.0, 41.2, 28.9)
    T_cw = np.eye(4)  # camera at the origin looking up +z (the triangles lie at z = 40..90)
    out = renderer.render(scene, cam, T_cw, ids=True, near=0.5, far=500.0)
    depth, face, _ = reference_render(cam, T_cw, np.stack([m.vertices for m in meshes]))
    inner = interior(face)
    assert inner.sum() > 500
    assert np.array_equal(out.ids[inner], face[inner] + 1)
    rel = np.abs(out.depth[inner] - depth[inner]) / depth[inner]
    assert rel.max() < 1e-4
    # coverage agrees everywhere except near visible edges
    assert np.array_equal(out.depth[inner] > 0, depth[inner] > 0)
    assert np.all(out.ids[face < 0 & ~inner] >= -1)


def test_textured_quad_rgb_matches_reference(renderer):
    h, w = 48, 64
    yy, xx = np.mgrid[0:h, 0:w]
    tex = np.stack(
        [
            127 + 100 * np.sin(xx / 9.0),
            127 + 100 * np.cos(yy / 7.0),
            (xx * 2 + yy * 2) % 256 * 0 + 60 + xx + yy,
        ],
        axis=-1,
    ).astype(np.uint8)
    verts = np.array([[-20.0, -15.0, 0.0], [20.0, -15.0, 0.0], [20.0, 15.0, 0.0], [-20.0, 15.0, 0.0]])
    uv = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])  # north edge = texture row 0
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    scene = Scene()
    scene.add_mesh(TexturedMesh(verts, faces, uv, tex))
    cam = PinholeCamera(120, 90, 150.0, 140.0, 61.3, 43.6)
    T_cw = look_at((5.0, -40.0, 45.0), (0.0, 0.0, 0.0))
    out = renderer.render(scene, cam, T_cw)
    depth, face, bary = reference_render(cam, T_cw, verts[faces])
    inner = interior(face) & (face >= 0)
    assert inner.sum() > 2000
    ref_uv = np.einsum("hwk,hwkc->hwc", bary, uv[faces][np.maximum(face, 0)])
    ref = sample_bilinear(tex, ref_uv)
    diff = np.abs(out.rgb[inner].astype(np.float64) - ref[inner])
    assert diff.mean() < 1.0 and diff.max() <= 4.0, (diff.mean(), diff.max())
    assert np.allclose(out.depth[inner], depth[inner], rtol=1e-5)


def test_points_land_in_the_pixel_whose_centre_is_nearest(renderer):
    """Tiny squares (1.2 px) around known points: the pixel round(project(P)) shows that point's id."""
    cam = PinholeCamera(64, 48, 58.0, 71.0, 37.3, 20.6)  # fx != fy, principal point off-centre
    rng = np.random.default_rng(7)
    Z = rng.uniform(20, 60, 40)
    uv_target = rng.uniform([1, 1], [62, 46], (40, 2))
    # keep centres at least 0.25 px from a pixel boundary so the 1.2 px square covers exactly one centre
    uv_target = np.floor(uv_target) + rng.uniform(-0.25, 0.25, (40, 2))
    pts = np.stack([(uv_target[:, 0] - cam.cx) / cam.fx * Z, (uv_target[:, 1] - cam.cy) / cam.fy * Z, Z], -1)
    uv, _ = cam.project(pts)
    assert np.allclose(uv, uv_target)
    scene = Scene()
    for i, (p, z) in enumerate(zip(pts, Z)):
        half = 0.6 * z / np.array([cam.fx, cam.fy])  # 1.2 px side in the image
        sq = p + np.array(
            [[-half[0], -half[1], 0], [half[0], -half[1], 0], [half[0], half[1], 0], [-half[0], half[1], 0]]
        )
        col = np.full((4, 3), 255, np.uint8)
        scene.add_mesh(
            TexturedMesh(sq, np.array([[0, 1, 2], [0, 2, 3]]), instance_id=i + 1, vertex_colors=col)
        )
    out = renderer.render(scene, cam, np.eye(4), ids=True, near=0.5, far=100.0)
    pix = np.rint(uv).astype(int)
    got = out.ids[pix[:, 1], pix[:, 0]]
    assert np.array_equal(got, np.arange(1, 41)), got
    assert np.count_nonzero(out.ids >= 0) == 40  # each square covers exactly one pixel centre


def test_triangle_coverage_is_exactly_the_pixel_centres_inside(renderer):
    cam = PinholeCamera(64, 48, 61.0, 57.0, 30.2, 25.9)
    rng = np.random.default_rng(11)
    for _ in range(5):
        uv = rng.uniform([-5, -5], [69, 53], (3, 2))
        z = 30.0
        tri = np.stack(
            [(uv[:, 0] - cam.cx) / cam.fx * z, (uv[:, 1] - cam.cy) / cam.fy * z, np.full(3, z)], -1
        )
        scene = Scene()
        scene.add_mesh(TexturedMesh(tri, np.array([[0, 1, 2]]), vertex_colors=np.full((3, 3), 200, np.uint8)))
        out = renderer.render(scene, cam, np.eye(4), near=0.5, far=100.0)
        _, face, bary = reference_render(cam, np.eye(4), tri[None])
        u, v = np.meshgrid(np.arange(64), np.arange(48))
        # distance of each pixel centre to the triangle's edges: skip the ambiguous ones (tie rules)
        d = np.min(
            [_edge_distance(u, v, uv[i], uv[(i + 1) % 3]) for i in range(3)],
            axis=0,
        )
        clear = d > 1e-3
        assert np.array_equal((out.depth > 0)[clear], (face >= 0)[clear])


def _edge_distance(u, v, a, b):
    ab = b - a
    t = np.clip(((u - a[0]) * ab[0] + (v - a[1]) * ab[1]) / (ab @ ab), 0, 1)
    return np.hypot(u - a[0] - t * ab[0], v - a[1] - t * ab[1])


def test_render_is_bit_identical_across_runs_and_renderers(renderer):
    from uavloc.render import Renderer

    gm = plane_map(5.0, -100.0, 100.0, n=129, res=1.5, seed=2)
    gm.dsm[:] = 5.0 + 3.0 * np.sin(np.arange(129) / 7.0)[None, :]
    scene = Scene.from_geomap(gm, tile_cells=32)
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5)
    T_cw = look_at((-20.0, -50.0, 120.0), (0.0, 0.0, 0.0))
    a = renderer.render(scene, cam, T_cw, ids=True)
    b = renderer.render(scene, cam, T_cw, ids=True)
    with Renderer(32, 32) as other:
        c = other.render(scene, cam, T_cw, ids=True)
    for x in (b, c):
        assert a.rgb.tobytes() == x.rgb.tobytes()
        assert a.depth.tobytes() == x.depth.tobytes()
        assert a.ids.tobytes() == x.ids.tobytes()
