"""Renderer behaviour beyond the reference comparison: dynamic objects and ids, frustum culling,
distorted cameras, background, life cycle, and one-line errors for bad input or a missing EGL."""

from __future__ import annotations

import numpy as np
import pytest

import uavloc.render.renderer as renderer_module
from uavloc.errors import InputError, UavlocError
from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.map import GeoMap, TexturedMesh
from uavloc.render import Renderer, Scene

from .reference import look_at

FRAME = LocalFrame.from_deg(47.0, 8.0, 400.0)


def hill_map(n=129, res=4.0, seed=0):
    rng = np.random.default_rng(seed)
    r, c = np.mgrid[0:n, 0:n]
    dsm = 20 * np.sin(r / 15.0) * np.cos(c / 11.0)
    half = (n - 1) * res / 2
    return GeoMap.from_arrays(
        FRAME, dsm, -half, half, res, rng.integers(0, 256, (2 * n, 2 * n, 3), dtype=np.uint8)
    )


def cube(size=4.0, instance_id=5, colour=(250, 10, 10)):
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * size / 2
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])  # fmt: skip
    return TexturedMesh(
        v, f, instance_id=instance_id, vertex_colors=np.tile(np.uint8(colour), (8, 1)), name="cube"
    )


CAM = PinholeCamera(64, 48, 40.0, 40.0, 31.5, 23.5)
NADIR = look_at((0.0, 0.0, 200.0), (0.0, 0.001, 0.0), up=(0.0, 1.0, 0.0))


def test_dynamic_object_follows_its_pose_and_reports_its_id(renderer):
    scene = Scene.from_geomap(hill_map(), tile_cells=32)
    scene.add_mesh(cube(), dynamic=True)
    T_wo = np.eye(4)
    T_wo[:3, 3] = (20.0, -10.0, 60.0)  # hovering above the hills
    out = renderer.render(scene, CAM, NADIR, object_poses={5: T_wo}, ids=True)
    uv, _ = CAM.project((NADIR[:3, :3] @ T_wo[:3, 3] + NADIR[:3, 3])[None])
    u, v = np.rint(uv[0]).astype(int)
    assert out.ids[v, u] == 5 and tuple(out.rgb[v, u]) == (250, 10, 10)
    assert out.depth[v, u] == pytest.approx(200.0 - 60.0 - 2.0, abs=1e-3)  # top face of the 4 m cube
    assert set(np.unique(out.ids)) == {0, 5}  # terrain is instance 0, nothing left undrawn
    hidden = renderer.render(scene, CAM, NADIR, ids=True)  # no pose: the dynamic object is not drawn
    assert 5 not in hidden.ids


def test_culling_changes_nothing_but_the_work(renderer, monkeypatch):
    scene = Scene.from_geomap(hill_map(), tile_cells=16)
    T_cw = look_at((-100.0, -100.0, 80.0), (0.0, 0.0, 0.0))
    culled = renderer.render(scene, CAM, T_cw, ids=True)
    calls = []
    real = renderer_module.boxes_in_frustum

    def keep_all(lo, hi, planes):
        calls.append(real(lo, hi, planes).sum())
        return np.ones(len(np.atleast_2d(lo)), bool)

    monkeypatch.setattr(renderer_module, "boxes_in_frustum", keep_all)
    full = renderer.render(scene, CAM, T_cw, ids=True)
    assert calls[0] < len(scene)  # some tiles were outside the view
    assert np.array_equal(culled.rgb, full.rgb) and np.array_equal(culled.depth, full.depth)


def test_distorted_camera_is_rendered_by_remapping(renderer):
    gm = GeoMap.from_arrays(FRAME, np.zeros((257, 257)), -256.0, 256.0, 2.0)
    scene = Scene.from_geomap(gm, tile_cells=64)
    pts = np.array([[x, y, 0.0] for x in (-60.0, 0.0, 45.0) for y in (-40.0, 10.0, 50.0)])
    for i, p in enumerate(pts):
        scene.add_mesh(
            cube(size=6.0, instance_id=i + 1).transformed(
                np.r_[np.c_[np.eye(3), p + [0, 0, 3.0]], [[0, 0, 0, 1]]]
            )
        )
    cam = PinholeCamera(96, 72, 70.0, 72.0, 47.1, 36.3, (-0.25, 0.07, 0.001, -0.001, 0.0))
    T_cw = look_at((0.0, 0.0, 150.0), (0.0, 0.001, 0.0), up=(0.0, 1.0, 0.0))
    out = renderer.render(scene, cam, T_cw, ids=True)
    assert out.rgb.shape == (72, 96, 3) and out.ids.dtype == np.int32
    top = pts + [0, 0, 6.0]
    uv, _ = cam.project(top @ T_cw[:3, :3].T + T_cw[:3, 3])  # distorted projection
    pix = np.rint(uv).astype(int)
    assert np.array_equal(out.ids[pix[:, 1], pix[:, 0]], np.arange(1, 10))
    ground = (out.ids == 0) & (out.depth > 0)
    assert np.allclose(
        out.depth[ground], 150.0, atol=1e-3
    )  # camera z of the flat ground, unchanged by distortion
    plain = renderer.render(scene, cam, T_cw, ids=True, distortion="ignore")
    assert not np.array_equal(plain.ids, out.ids)
    with pytest.raises(InputError, match="distortion"):
        renderer.render(scene, cam, T_cw, distortion="error")


def test_background_and_life_cycle():
    scene = Scene()
    scene.add_mesh(cube())
    with Renderer(16, 16, background=(10, 20, 30)) as r:
        cam = PinholeCamera(16, 16, 100.0, 100.0, 7.5, 7.5)
        out = r.render(scene, cam, look_at((0, 0, 50.0), (0, 0.001, 0), up=(0, 1, 0)), ids=True)
        assert tuple(out.rgb[0, 0]) == (10, 20, 30) and out.depth[0, 0] == 0 and out.ids[0, 0] == -1
        assert tuple(out.rgb[8, 8]) == (250, 10, 10)
        assert r.gl_renderer  # logged at INFO too
    with pytest.raises(InputError, match="closed"):
        r.render(scene, cam, np.eye(4))
    r.close()  # idempotent


def test_anisotropy_defaults_off_on_software_rasterisers_only(renderer):
    """llvmpipe's anisotropic filter can take minutes on one view (renderer.default_anisotropy)."""
    assert renderer_module.default_anisotropy("llvmpipe (LLVM 15.0.6, 256 bits)") == 1.0
    assert renderer_module.default_anisotropy("NVIDIA H100 80GB HBM3/PCIe/SSE2") == 8.0
    want = renderer_module.default_anisotropy(renderer.ctx.info["GL_RENDERER"])
    assert renderer.anisotropy == min(want, max(1.0, float(renderer.ctx.max_anisotropy or 1.0)))
    with Renderer(16, 16, anisotropy=4.0) as r:  # an explicit setting is kept (clamped to the driver's cap)
        assert r.anisotropy == min(4.0, max(1.0, float(r.ctx.max_anisotropy or 1.0)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(T_cw=np.full((4, 4), np.nan)), "NaN or inf"),
        (dict(T_cw=np.eye(3)), "4x4"),
        (dict(T_cw=np.diag([2.0, 1, 1, 1])), "rigid"),
        (dict(T_cw="pose"), "numeric"),
        (dict(near=0.0), "0 < near < far"),
        (dict(far=np.inf), "0 < near < far"),
        (dict(camera=np.eye(3)), "PinholeCamera"),
        (dict(object_poses={5: np.full((4, 4), np.inf)}), r"object_poses\[5\]"),
        (dict(distortion="fisheye"), "distortion must be"),
    ],
)
def test_bad_render_input_is_a_one_line_error(renderer, kwargs, match):
    scene = Scene.from_geomap(hill_map(n=33), tile_cells=16)
    args = dict(camera=CAM, T_cw=NADIR)
    args.update(kwargs)
    with pytest.raises(InputError, match=match) as exc:
        renderer.render(scene, **args)
    assert "\n" not in str(exc.value)


def test_pose_far_outside_the_map_is_refused(renderer):
    scene = Scene.from_geomap(hill_map(n=33), tile_cells=16)
    T = look_at((4.7e6, 0.8e6, 300.0), (4.7e6, 0.8e6 + 1, 0.0))  # ECEF-like metres used as ENU
    with pytest.raises(InputError, match="outside the map") as exc:
        renderer.render(scene, CAM, T)
    assert "\n" not in str(exc.value) and "ENU frame" in str(exc.value)


def test_nan_intrinsics_are_refused_in_one_line():
    with pytest.raises(ValueError, match="fx must be") as exc:
        PinholeCamera(64, 48, float("nan"), 40.0, 31.5, 23.5)
    assert "\n" not in str(exc.value)


def test_missing_egl_is_a_one_line_error_naming_the_packages(monkeypatch):
    import moderngl

    def no_egl(*args, **kwargs):
        raise Exception("libEGL.so: cannot open shared object file: No such file or directory\nmore detail")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(UavlocError) as exc:
        Renderer(32, 32)
    msg = str(exc.value)
    assert "\n" not in msg and "libegl1" in msg and "libgl1-mesa-dri" in msg and "libEGL.so" in msg
    with pytest.raises(InputError, match="egl"):
        Renderer(32, 32, backend="x11")


def test_two_renderers_in_one_thread_do_not_disturb_each_other(renderer):
    """Each call makes its own context current (a second context once left the first one drawing garbage)."""
    scene = Scene.from_geomap(hill_map(n=65), tile_cells=16)
    scene.add_mesh(cube(), dynamic=True)
    pose = {5: np.r_[np.c_[np.eye(3), [0.0, 0.0, 40.0]], [[0, 0, 0, 1]]]}
    first = renderer.render(scene, CAM, NADIR, object_poses=pose, ids=True)
    other = Renderer(8, 8)
    second = other.render(scene, CAM, NADIR, object_poses=pose, ids=True)
    again = renderer.render(scene, CAM, NADIR, object_poses=pose, ids=True)
    other.close()
    last = renderer.render(scene, CAM, NADIR, object_poses=pose, ids=True)
    for out in (second, again, last):
        assert np.array_equal(out.ids, first.ids) and np.array_equal(out.depth, first.depth)


def test_levels_of_detail_keep_coverage_and_bound_the_error():
    gm = hill_map(n=257, res=2.0)
    scene = Scene.from_geomap(gm, tile_cells=32)
    cam = PinholeCamera(128, 96, 80.0, 80.0, 63.5, 47.5)
    T_cw = look_at((-150.0, -220.0, 160.0), (20.0, 30.0, 0.0))
    with Renderer(128, 96) as exact, Renderer(128, 96, lod_error_px=1.0) as lod:
        a = exact.render(scene, cam, T_cw)
        b = lod.render(scene, cam, T_cw)
        flat = Scene.from_geomap(
            GeoMap.from_arrays(FRAME, np.full((257, 257), 3.0), -256.0, 256.0, 2.0), tile_cells=32
        )
        fa, fb = exact.render(flat, cam, T_cw), lod.render(flat, cam, T_cw)
    assert not np.array_equal(a.depth, b.depth)  # coarser levels were used
    # no cracks: the same pixels are covered, except for a sliver at the map's outer edge
    assert np.mean((a.depth > 0) != (b.depth > 0)) < 0.002
    both = (a.depth > 0) & (b.depth > 0)
    rel = np.abs(a.depth[both] - b.depth[both]) / a.depth[both]
    assert np.median(rel) < 1e-3 and np.percentile(rel, 99) < 0.02
    # a plane is exact at every level, so LOD changes its depth only at rounding level
    assert np.array_equal(fa.depth > 0, fb.depth > 0)
    assert np.abs(fa.depth - fb.depth).max() < 1e-3


def test_bad_lod_setting():
    with pytest.raises(InputError, match="lod_error_px"):
        Renderer(8, 8, lod_error_px=-1.0)


def test_a_renderer_then_triton_in_one_process_does_not_crash():
    """triton bundles LLVM; imported after Mesa's llvmpipe it segfaulted. The renderer preloads it."""
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("triton") is None:
        pytest.skip("triton is not installed")
    code = (
        "from uavloc.render import Renderer, Scene\n"
        "from uavloc.geometry import PinholeCamera\n"
        "import numpy as np\n"
        "r = Renderer(8, 8)\n"
        "r.render(Scene(), PinholeCamera(8, 8, 8.0, 8.0, 3.5, 3.5), np.eye(4))\n"
        "import triton\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", (out.returncode, out.stderr[-500:])
