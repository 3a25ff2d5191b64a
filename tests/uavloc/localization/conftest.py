"""A small textured terrain map and a flight over it, rendered once per session for the tracker tests."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.geometry.se3 import make_pose


def look_at_T_cw(centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World->camera pose of an OpenCV camera at ``centre`` looking at ``target`` (image top ~ north/up)."""
    z = target - centre
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[2]) > 0.99 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_wc = np.stack([x, y, z], 1)
    return make_pose(R_wc.T, -R_wc.T @ centre)


@pytest.fixture(scope="session")
def terrain_scene():
    """(scene, geomap): 600 m square of smooth hills with a high-contrast multi-scale texture."""
    from uavloc.map import GeoMap
    from uavloc.render import Scene

    rng = np.random.default_rng(3)
    n = 151
    y, x = np.mgrid[0:n, 0:n] * 4.0 - 300.0
    dsm = 20 * np.sin(x / 90.0) * np.cos(y / 70.0) + 8 * np.sin((x + y) / 35.0)
    import cv2

    tex = np.zeros((600, 600), np.float32)
    for scale in (4, 16, 64):
        noise = rng.random((600 // scale, 600 // scale)).astype(np.float32)
        tex += cv2.resize(noise, (600, 600), interpolation=cv2.INTER_CUBIC)
    tex = (255 * (tex - tex.min()) / (tex.max() - tex.min())).astype(np.uint8)
    ortho = np.stack([tex, np.flipud(tex), tex.T], -1)
    geomap = GeoMap.from_arrays(
        LocalFrame.from_deg(47.0, 8.0, 500.0), dsm, -300.0, 300.0, 4.0, ortho
    )  # x0, y0 = north-west cell
    return Scene.from_geomap(geomap), geomap


@pytest.fixture(scope="session")
def flight(terrain_scene, renderer):
    """12 frames at 10 Hz of an oblique camera flying east at 20 m/s, 150 m above the terrain."""
    scene, _ = terrain_scene
    camera = PinholeCamera(128, 96, 100.0, 100.0, 63.5, 47.5)
    poses, images, depths = [], [], []
    for i in range(12):
        centre = np.array([-60.0 + 2.0 * i, -40.0, 150.0])
        T = look_at_T_cw(centre, centre + np.array([10.0, 60.0, -150.0]))
        out = renderer.render(scene, camera, T)
        poses.append(T)
        images.append(out.rgb)
        depths.append(out.depth)
    return camera, np.stack(poses), images, depths


@pytest.fixture(scope="session")
def renderer():
    from uavloc.render import Renderer

    with Renderer(64, 48) as r:
        yield r
