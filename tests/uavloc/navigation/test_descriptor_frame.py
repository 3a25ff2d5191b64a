"""Segments are described in the world's orientation: the grid SegMap sees is then the same from any
heading, and the navigator, its real-time front end and build-map all rotate the points so."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uavloc.errors import InputError
from uavloc.geometry import make_pose, quat_to_matrix, transform_points
from uavloc.geometry.frames import R_BC_FORWARD
from uavloc.navigation.config import NavigationConfig, load_navigation_config
from uavloc.navigation.frontend import SegmentFrontEnd
from uavloc.navigation.maps import FrameSegments, descriptor_rotation
from uavloc.navigation.pipeline import Navigator
from uavloc.navigation.realtime import CapturedFrame
from uavloc.navigation.synthetic_scene import make_synthetic_flight
from uavloc.segments.preprocess import align_to_principal_axis, voxelize


def _chair(rng: np.random.Generator) -> np.ndarray:
    """An asymmetric object in the world (z up): a seat slab and a back on one side."""
    seat = rng.uniform([-0.25, -0.2, 0.45], [0.25, 0.2, 0.5], (1500, 3))
    back = rng.uniform([0.2, -0.2, 0.5], [0.25, 0.2, 1.0], (800, 3))
    return np.concatenate([seat, back]) + [2.0, 1.0, 0.0]


def _camera_at(yaw_deg: float, target: np.ndarray) -> np.ndarray:
    """T_wc of a level forward camera 3 m from ``target`` at heading ``yaw_deg``, looking at it."""
    yaw = np.radians(yaw_deg)
    R_wb = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    centre = target - 3.0 * R_wb[:, 0] + [0.0, 0.0, 0.3]
    return make_pose(R_wb @ R_BC_FORWARD, centre)


def _grid(points: np.ndarray) -> np.ndarray:
    index = np.zeros(len(points), dtype=np.int64)
    aligned, _ = align_to_principal_axis(points, index, 1)
    grids, _ = voxelize(aligned, index, 1, (32, 32, 16), 0.1, "mean")
    return grids[0] > 0


def test_world_oriented_points_give_one_grid_from_any_heading():
    """Two views 70 deg apart: the same SegMap grid in the world's orientation, different in the camera's."""
    chair = _chair(np.random.default_rng(0))
    grids_w, grids_c = [], []
    for yaw in (0.0, 70.0):
        T_wc = _camera_at(yaw, chair.mean(0))
        frame = FrameSegments.from_list(
            0.0, [transform_points(np.linalg.inv(T_wc), chair)], [0], [[0, 0]], T_wc=T_wc
        )
        (world,) = frame.segments(descriptor_rotation("world", T_wc))
        (camera,) = frame.segments(descriptor_rotation("camera", T_wc))
        grids_w.append(_grid(world))
        grids_c.append(_grid(camera))
    differ_w = np.mean(grids_w[0] != grids_w[1]) / np.mean(grids_w[0])
    differ_c = np.mean(grids_c[0] != grids_c[1]) / np.mean(grids_c[0])
    assert differ_w < 0.05 and differ_c > 0.5


def test_segments_rotation_and_bad_frames():
    rng = np.random.default_rng(1)
    pts = [rng.normal(size=(20, 3)), rng.normal(size=(7, 3))]
    frame = FrameSegments.from_list(0.0, pts, [0, 1], np.zeros((2, 2)))
    R = quat_to_matrix(np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2]))
    for got, want in zip(frame.segments(R), pts):
        np.testing.assert_allclose(got, (R @ want.T).T, atol=1e-12)
    assert all(np.array_equal(a, b) for a, b in zip(frame.segments(), pts))
    with pytest.raises(InputError, match="attitude"):
        descriptor_rotation("world", None)
    with pytest.raises(InputError, match="choose one of"):
        descriptor_rotation("body", np.eye(3))
    with pytest.raises(Exception, match="descriptor_frame"):
        load_navigation_config(overrides={"descriptor_frame": "body"})


@pytest.fixture(scope="module")
def flight():
    return make_synthetic_flight(duration_s=3.0, seed=0)


def _recording():
    seen: list[list[np.ndarray]] = []

    def describe(segments):
        seen.append([np.array(s) for s in segments])
        return np.zeros((len(segments), 16), np.float32)

    return seen, describe


def _navigator_until(flight, config: NavigationConfig, describe, t_end: float) -> Navigator:
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, config, describe)
    tr = flight.truth
    nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
    for t, g, a in zip(flight.t_imu, flight.imu.gyro, flight.imu.accel):
        if t > t_end:
            break
        nav.add_imu(t, g, a)
    return nav


def test_navigator_describes_with_the_predicted_attitude(flight):
    """Checked against the ground-truth attitude at the frame time (the prediction is 1 s of IMU)."""
    seen, describe = _recording()
    frame = copy.copy(next(f for f in flight.frames if f.t > 1.0 and len(f) >= 3))
    frame.descriptors, frame.T_wc = None, None
    _navigator_until(flight, NavigationConfig(), describe, frame.t + 0.05).add_frame(frame)
    q = flight.truth.resample(np.array([frame.t])).q[0]
    R_wc_true = quat_to_matrix(q) @ flight.T_bc[:3, :3]
    assert len(seen) == 1 and len(seen[0]) == len(frame)
    for got, cam in zip(seen[0], frame.segments()):
        np.testing.assert_allclose(got, cam @ R_wc_true.T, atol=0.02 * np.abs(cam).max())
    # a camera-frame describer gets the camera-frame points unchanged
    seen.clear()
    frame.descriptors = None
    cfg = NavigationConfig(descriptor_frame="camera")
    _navigator_until(flight, cfg, describe, frame.t + 0.05).add_frame(frame)
    assert all(np.array_equal(a, b) for a, b in zip(seen[0], frame.segments()))


def test_navigator_refuses_a_map_described_in_another_frame(flight):
    gmap = copy.copy(flight.global_map)
    gmap.meta = {**gmap.meta, "descriptor_frame": "camera"}
    with pytest.raises(InputError, match="descriptor_frame"):
        Navigator(gmap, flight.camera, flight.T_bc, NavigationConfig())
    Navigator(gmap, flight.camera, flight.T_bc, NavigationConfig(descriptor_frame="camera"))


def test_realtime_front_end_rotates_with_the_given_attitude(flight):
    """The live describe stage takes the navigator's latest attitude (``current_descriptor_rotation``)."""
    seen, describe = _recording()
    frame = next(f for f in flight.frames if len(f) >= 2)
    front = SegmentFrontEnd(None, flight.camera)
    front.segments_from_masks = lambda out, rgb, depth, t, T_wc=None: copy.copy(frame)
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, NavigationConfig())
    tr = flight.truth
    nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
    _, extract = front.stages(describe, rotation=nav.current_descriptor_rotation)
    captured = CapturedFrame(frame.t, np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32))
    out = extract((captured, None))
    R_wc0 = quat_to_matrix(tr.q[0]) @ flight.T_bc[:3, :3]
    assert out.descriptors.shape == (len(frame), 16)
    for got, cam in zip(seen[0], frame.segments()):
        np.testing.assert_allclose(got, cam @ R_wc0.T, atol=1e-9)
