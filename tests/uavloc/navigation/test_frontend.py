"""The RGB-D front end's glue on the real TUM frame: folder reading, 16-bit depth scaling, Mask R-CNN
outputs (1-based labels, [K,1,H,W] probabilities) -> camera-frame segments, against a direct
back-projection of the same mask pixels."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera
from uavloc.navigation.frontend import MaskRcnnFrontEnd, load_rgbd, read_rgbd_sequence
from uavloc.segments.extraction import ExtractionConfig


class _StubModel:
    """Stands in for the ONNX session: two box masks, torchvision's 1-based labels."""

    def __init__(self, h, w):
        m = np.zeros((2, 1, h, w), np.float32)
        m[0, 0, 100:200, 150:300] = 0.9
        m[1, 0, 300:420, 350:500] = 0.8
        self.out = {"masks": m, "labels": np.array([3, 1]), "scores": np.array([0.9, 0.7], np.float32)}

    def run(self, image):
        assert image.shape[:2] == (1, 3) and image.dtype == np.float32 and image.max() <= 1.0
        return self.out


def test_rgbd_folder_to_camera_frame_segments(tmp_path, shared_data):
    src = shared_data / "rgbd_frames"
    seq = tmp_path / "seq"
    (seq / "rgb").mkdir(parents=True)
    (seq / "depth").mkdir()
    shutil.copy(src / "TUM_color.png", seq / "rgb" / "1000000000.png")
    shutil.copy(src / "TUM_depth.png", seq / "depth" / "1000000000.png")
    cam = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
    (seq / "intrinsics.json").write_text(json.dumps({**cam.to_dict(), "depth_scale": 5000.0}))
    items, camera, scale = read_rgbd_sequence(seq)
    assert len(items) == 1 and items[0][0] == 1000000000 and scale == 5000.0 and camera == cam
    rgb, depth = load_rgbd(items[0][1], items[0][2], scale)
    assert (
        rgb.shape == (480, 640, 3) and depth.dtype == np.float32 and 0.3 < np.nanmedian(depth[depth > 0]) < 5
    )
    front = object.__new__(MaskRcnnFrontEnd)  # the glue without an ONNX file
    front.model, front.camera, front.class_names = _StubModel(480, 640), camera, []
    front.config = ExtractionConfig(min_points=50, voxel_m=0.0)
    frame = front(rgb, depth, 0.5)
    assert len(frame) == 2 and frame.t == 0.5 and frame.labels.tolist() == [2, 0]
    v, u = np.mgrid[100:200, 150:300]
    z = depth[100:200, 150:300]
    ok = (z > 0.1) & (z < 10.0)
    ref = np.stack([(u[ok] - 319.5) / 525 * z[ok], (v[ok] - 239.5) / 525 * z[ok], z[ok]], 1)
    np.testing.assert_allclose(frame.centroids()[0], ref.mean(0), atol=1e-5)
    np.testing.assert_allclose(frame.centres_px[0], [224.5, 149.5], atol=1e-9)


def test_rgbd_folder_errors(tmp_path):
    with pytest.raises(DataError, match="intrinsics.json"):
        read_rgbd_sequence(tmp_path)
