"""Ground targets: tracks on the roads, pixel positions = PinholeCamera.project, visibility from the id buffer."""

from __future__ import annotations

import numpy as np
import pytest

from datasets.synth.flights import Trajectory
from datasets.synth.targets import SPEEDS, TargetTrack, box, make_targets, observe, target_mesh
from datasets.synth.world.markings import resample
from datasets.synth.world.plan import Polyline
from uavloc.geometry import LocalFrame, PinholeCamera, transform_points

render = pytest.importorskip("uavloc.render")


def _flat_map(meshes=()):
    from uavloc.map import GeoMap

    rng = np.random.default_rng(0)
    dsm = np.zeros((101, 101), np.float32)
    ortho = rng.integers(60, 200, (202, 202, 3), dtype=np.uint8)
    return GeoMap.from_arrays(
        LocalFrame.from_deg(47.0, 7.4, 500.0), dsm, -100.0, 100.0, 2.0, ortho, list(meshes)
    )


def test_tracks_follow_the_roads_at_plausible_speeds():
    road = Polyline(np.array([[-300.0, -10.0], [0.0, 5.0], [300.0, 40.0]]), 8.0, "main")
    street = Polyline(np.array([[-50.0, 100.0], [50.0, 100.0]]), 9.0, "street")
    t = np.arange(300) / 30.0
    tracks = make_targets([road, street], t, np.zeros(2), lambda x, y: 0 * x + 2.0, np.random.default_rng(1))
    assert (
        tracks
        and len({tr.target_id for tr in tracks}) == len(tracks)
        and min(tr.target_id for tr in tracks) == 1
    )
    for tr in tracks:
        lines = (
            [street] if tr.kind == "person" else [road, street]
        )  # vehicles drive on main roads and streets
        d = np.full(len(tr.position), np.inf)
        for line in lines:
            pts, _ = resample(line.xy, 0.5)
            gap = (
                np.min(np.linalg.norm(tr.position[:, None, :2] - pts[None], axis=-1), axis=1) - line.width / 2
            )
            d = np.minimum(d, gap)
        assert d.max() <= 0.3
        speed = np.linalg.norm(np.diff(tr.position[:, :2], axis=0), axis=1) * 30.0
        lo, hi = SPEEDS[tr.kind]
        assert np.median(speed) <= hi * 1.01 and np.median(speed) >= lo * 0.9
        assert np.allclose(tr.position[:, 2], 2.0)


def _car(x: float, y: float, tid: int = 1) -> TargetTrack:
    return TargetTrack(tid, "car", (4.5, 1.85, 1.5), np.array([[x, y, 0.0]]), np.array([0.3]), (200, 30, 30))


def test_pixel_positions_match_project_and_visibility_uses_ids():
    cam = PinholeCamera(160, 120, 150.0, 150.0, 79.5, 59.5)
    T_cw = Trajectory(
        np.zeros(1), np.array([[0.0, -60.0, 120.0]]), np.zeros(1), np.radians([60.0]), np.zeros(1)
    ).T_cw()[0]
    cars = [_car(3.0, 4.0, 1), _car(-20.0, 10.0, 2)]
    # a tall static block right above car 2, between it and the camera
    v, f = box(np.array([-26.0, 2.0, 0.0]), np.array([-14.0, 18.0, 30.0]))
    from uavloc.map import TexturedMesh

    wall = TexturedMesh(v, f, instance_id=0, vertex_colors=np.full((8, 3), 90, np.uint8))
    scene = render.Scene.from_geomap(_flat_map([wall]))
    for tr in cars:
        scene.add_mesh(target_mesh(tr), dynamic=True)
    with render.Renderer(cam.width, cam.height) as ren:
        poses = {tr.target_id: tr.T_world_object()[0] for tr in cars}
        out = ren.render(scene, cam, T_cw, poses, near=1.0, far=2000.0, ids=True)
    obs = {o.target_id: o for o in observe(cars, 0, cam, T_cw, out.ids)}
    for tr in cars:
        uv, ok = cam.project(transform_points(T_cw, tr.centre()[0]))
        assert ok and np.allclose([obs[tr.target_id].u, obs[tr.target_id].v], uv, atol=1e-9)
    assert obs[1].visible and not obs[2].visible  # car 2 is hidden behind the block
    assert (out.ids == 1).sum() >= 5  # the car is drawn with its instance id


def test_targets_outside_the_image_are_not_reported():
    cam = PinholeCamera(64, 48, 60.0, 60.0, 31.5, 23.5)
    T_cw = Trajectory(
        np.zeros(1), np.array([[0.0, 0.0, 100.0]]), np.zeros(1), np.radians([90.0]), np.zeros(1)
    ).T_cw()[0]
    assert observe([_car(500.0, 0.0)], 0, cam, T_cw, None) == []
    near = observe([_car(0.0, 0.0)], 0, cam, T_cw, None)
    assert len(near) == 1 and not near[0].visible  # no id buffer -> not claimed visible
