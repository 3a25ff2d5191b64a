"""The RGB-D front end's glue on the real TUM frame: the project's RGB-D layout (uavloc.instseg.rgbd_io),
16-bit depth scaling, masks -> camera-frame segments, against a direct back-projection of the same pixels."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera
from uavloc.instseg.rgbd_io import Intrinsics, write_intrinsics, write_poses
from uavloc.navigation.frontend import SegmentFrontEnd, frames_from_sequence, read_rgbd_sequence


def _masks(rgb):
    h, w = rgb.shape[:2]
    m = np.zeros((2, h, w), bool)
    m[0, 100:200, 150:300] = True
    m[1, 300:420, 350:500] = True
    return m, np.array([2, 0]), np.array([0.9, 0.7]), np.array([17, 4])


def test_rgbd_sequence_to_camera_frame_segments(tmp_path, shared_data):
    src = shared_data / "rgbd_frames"
    seq = tmp_path / "seq"
    (seq / "rgb").mkdir(parents=True)
    (seq / "depth").mkdir()
    shutil.copy(src / "TUM_color.png", seq / "rgb" / "000000.png")
    shutil.copy(src / "TUM_depth.png", seq / "depth" / "000000.png")
    cam = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
    write_intrinsics(seq / "intrinsics.json", Intrinsics(cam, 5000.0))
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    write_poses(seq / "poses.csv", np.array([0.5]), ["000000"], T[None])
    items, camera, scale = read_rgbd_sequence(seq)
    assert len(items) == 1 and items[0].t == 0.5 and scale == 5000.0 and camera == cam
    frames, _ = frames_from_sequence(seq, None, _masks, extraction={"min_points": 50, "voxel_m": 0.0})
    frame = frames[0]
    assert len(frame) == 2 and frame.t == 0.5 and frame.labels.tolist() == [2, 0]
    assert frame.instance_ids.tolist() == [17, 4] and np.allclose(frame.T_wc, T)
    import cv2

    depth = cv2.imread(str(src / "TUM_depth.png"), cv2.IMREAD_UNCHANGED).astype(np.float64) / 5000.0
    v, u = np.mgrid[100:200, 150:300]
    z = depth[100:200, 150:300]
    ok = (z > 0.1) & (z < 10.0)
    ref = np.stack([(u[ok] - 319.5) / 525 * z[ok], (v[ok] - 239.5) / 525 * z[ok], z[ok]], 1)
    np.testing.assert_allclose(frame.centroids()[0], ref.mean(0), atol=1e-5)  # camera frame, not world
    np.testing.assert_allclose(frame.centres_px[0], [224.5, 149.5], atol=1e-9)
    strided, _ = frames_from_sequence(
        seq, None, _masks, extraction={"min_points": 50, "voxel_m": 0.0, "pixel_stride": 2}
    )
    even = ok & (v % 2 == 0) & (u % 2 == 0)  # rows 100, 102, ... and columns 150, 152, ...
    ref2 = np.stack([(u[even] - 319.5) / 525 * z[even], (v[even] - 239.5) / 525 * z[even], z[even]], 1)
    np.testing.assert_allclose(strided[0].centroids()[0], ref2.mean(0), atol=1e-5)
    assert len(strided[0].segment(0)) == even.sum()
    front = SegmentFrontEnd(_masks, cam, {"min_points": 50})
    assert (
        len(front(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.float32), 0.0)) == 0
    )  # no depth


def test_rgbd_sequence_errors(tmp_path):
    with pytest.raises(DataError, match="intrinsics"):
        read_rgbd_sequence(tmp_path)
