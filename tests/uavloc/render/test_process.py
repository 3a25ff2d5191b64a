"""The renderer in a child process: the same pixels as in-process, errors come back as one line."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.errors import InputError, UavlocError
from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.geometry.se3 import make_pose
from uavloc.render import Scene
from uavloc.render.process import RenderProcess


@pytest.fixture(scope="module")
def saved_map(tmp_path_factory):
    from uavloc.map import GeoMap

    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:65, 0:65] * 4.0
    dsm = 10 * np.sin(x / 40.0) + 5 * np.cos(y / 25.0)
    ortho = (rng.random((128, 128, 3)) * 255).astype(np.uint8)
    geomap = GeoMap.from_arrays(LocalFrame.from_deg(47.0, 8.0, 500.0), dsm, -128.0, 128.0, 4.0, ortho)
    folder = tmp_path_factory.mktemp("map") / "geomap"
    geomap.save(folder)
    return folder, geomap


def _nadir(x: float, y: float, z: float) -> np.ndarray:
    R_cw = np.diag([1.0, -1.0, -1.0])  # camera looks down, image top = north
    return make_pose(R_cw, -R_cw @ np.array([x, y, z]))


def test_child_renders_what_the_parent_would(saved_map, renderer):
    folder, geomap = saved_map
    camera = PinholeCamera(96, 64, 80.0, 80.0, 47.5, 31.5)
    T = _nadir(5.0, -3.0, 150.0)
    with RenderProcess("uavloc.render.process:geomap_scene", (str(folder),)) as proc:
        remote = proc.render(camera, T, near=1.0, far=5000.0)
        with pytest.raises(UavlocError, match="outside the map"):
            proc.render(camera, _nadir(90_000.0, 0.0, 150.0), far=5000.0)
        again = proc.render(camera, T, near=1.0, far=5000.0)  # still serving after an error
    local = renderer.render(Scene.from_geomap(geomap), camera, T, near=1.0, far=5000.0)
    np.testing.assert_array_equal(remote.rgb, local.rgb)
    np.testing.assert_array_equal(remote.depth, local.depth)
    np.testing.assert_array_equal(again.depth, local.depth)
    assert np.any(local.depth > 0)
    with pytest.raises(InputError, match="closed"):
        proc.render(camera, T)
    proc.close()  # idempotent


def test_a_scene_that_cannot_load_is_one_line(tmp_path):
    with pytest.raises(UavlocError, match="could not load the scene"):
        RenderProcess("uavloc.render.process:geomap_scene", (str(tmp_path / "no_map"),))


def test_a_dead_child_is_reported_not_awaited(saved_map):
    folder, _ = saved_map
    camera = PinholeCamera(32, 32, 30.0, 30.0, 15.5, 15.5)
    proc = RenderProcess("uavloc.render.process:geomap_scene", (str(folder),))
    proc._process.kill()
    proc._process.join(timeout=10)
    with pytest.raises(UavlocError, match="render process died"):
        proc.render(camera, _nadir(0.0, 0.0, 150.0))
    proc.close()
