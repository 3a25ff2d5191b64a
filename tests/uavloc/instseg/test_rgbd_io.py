"""RGB-D sequence I/O: poses and intrinsics round trips, uint16 depth, real TUM depth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry.camera import PinholeCamera
from uavloc.geometry.rotations import so3_exp
from uavloc.instseg.rgbd_io import (
    Intrinsics,
    read_depth_png,
    read_intrinsics,
    read_poses,
    write_depth_png,
    write_intrinsics,
    write_poses,
)


def test_poses_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] = so3_exp(rng.normal(size=(5, 3)))
    T[:, :3, 3] = rng.normal(size=(5, 3))
    write_poses(tmp_path / "poses.csv", np.arange(5) / 30.0, [f"{i:06d}" for i in range(5)], T)
    stamps, names, back = read_poses(tmp_path / "poses.csv")
    np.testing.assert_allclose(back, T, atol=1e-6)
    np.testing.assert_allclose(stamps, np.arange(5) / 30.0, atol=1e-6)
    assert names[2] == "000002"
    (tmp_path / "bad.csv").write_text("t,x\n1,2\n")
    with pytest.raises(DataError, match="first line"):
        read_poses(tmp_path / "bad.csv")
    good = (tmp_path / "poses.csv").read_text().splitlines()
    for broken in ("0.1,000001,1,2,nan,1,0,0,0", "0.1,000001,1,2,3,0,0,0,0"):
        (tmp_path / "nan.csv").write_text("\n".join([*good[:2], broken, *good[3:]]) + "\n")
        with pytest.raises(DataError, match="line 3 has a NaN/inf value or a zero quaternion"):
            read_poses(tmp_path / "nan.csv")


def test_intrinsics_and_depth(tmp_path, shared_data):
    intr = Intrinsics(PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5), depth_scale=5000.0)
    write_intrinsics(tmp_path / "k.json", intr)
    back = read_intrinsics(tmp_path / "k.json")
    np.testing.assert_array_equal(back.K, intr.K)
    assert back.depth_scale == 5000.0
    tum = read_depth_png(shared_data / "rgbd_frames" / "TUM_depth.png", 5000.0)
    raw = cv2.imread(str(shared_data / "rgbd_frames" / "TUM_depth.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(tum, raw.astype(np.float32) / 5000.0)
    write_depth_png(tmp_path / "d.png", tum, 1000.0)
    mm = read_depth_png(tmp_path / "d.png", 1000.0)
    assert np.abs(mm - tum).max() <= 0.0005 + 1e-6 and ((mm > 0) == (tum > 0)).all()
    (tmp_path / "k2.json").write_text('{"width": 4}')
    with pytest.raises(DataError, match="no 'height'"):
        read_intrinsics(tmp_path / "k2.json")
