"""Depth -> points on the real TUM/NYU frames, checked independently; the segmenter on real data."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from datasets.segmap.rgbd import (
    NYU_DEPTH_K,
    TUM_K,
    SegmenterConfig,
    depth_to_points,
    read_depth_png,
    read_nyu_depth,
    read_pgm_u16,
    segment_depth_image,
    segment_points,
)

FRAMES = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "rgbd_frames"
needs_frames = pytest.mark.skipif(
    not (FRAMES / "TUM_depth.png").is_file(), reason="../shared/data not present"
)


@needs_frames
def test_tum_points_match_opencv_back_projection():
    depth = read_depth_png(FRAMES / "TUM_depth.png")
    raw = cv2.imread(str(FRAMES / "TUM_depth.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(depth, raw.astype(np.float32) / 5000.0)
    points, pixels = depth_to_points(depth, TUM_K)
    assert len(points) == np.count_nonzero(raw)
    # independent: OpenCV normalises the pixel coordinates with K (no distortion), then scale by z
    rays = cv2.undistortPoints(pixels.reshape(-1, 1, 2).astype(np.float64), TUM_K, None).reshape(-1, 2)
    z = raw[pixels[:, 1].astype(int), pixels[:, 0].astype(int)] / 5000.0
    np.testing.assert_allclose(points, np.c_[rays * z[:, None], z], atol=1e-9)
    assert 0.3 < np.median(points[:, 2]) < 8.0  # a desk scene at a few metres


@needs_frames
def test_nyu_depth_is_little_endian_disparity():
    big = cv2.imread(str(FRAMES / "NYU_depth.pgm"), cv2.IMREAD_UNCHANGED)  # standard PGM read
    np.testing.assert_array_equal(read_pgm_u16(FRAMES / "NYU_depth.pgm", ">"), big)
    raw = read_pgm_u16(FRAMES / "NYU_depth.pgm", "<")
    np.testing.assert_array_equal(raw, big.byteswap())
    depth = read_nyu_depth(FRAMES / "NYU_depth.pgm")
    valid = depth > 0
    np.testing.assert_allclose(depth[valid], 351.3 / (1092.5 - raw[valid].astype(np.float64)), rtol=1e-6)
    assert np.all(raw[~valid] >= 1092)  # 2047 = no reading
    assert 0.8 < valid.mean() and 1.0 < np.median(depth[valid]) < 6.0


@needs_frames
def test_segmenter_on_real_tum_frame():
    depth = read_depth_png(FRAMES / "TUM_depth.png")
    seg, planes = segment_depth_image(depth, TUM_K, seed=0)
    assert 1 <= len(planes) <= 5
    assert any(abs(n[1]) > 0.7 for n, _ in planes)  # the desk top / floor: normal along camera y
    assert 8 <= seg.n_segments <= 60
    assert np.all(seg.counts >= SegmenterConfig().min_points) and np.all(np.diff(seg.counts) <= 0)
    assert len(np.unique(seg.points, axis=0)) == len(seg.points)  # segments are disjoint
    extents = np.array([np.ptp(seg.segment(i), axis=0) for i in range(seg.n_segments)])
    assert np.all(extents.max(axis=1) < 4.0)  # objects, not the room


@needs_frames
def test_segmenter_on_real_nyu_frame():
    seg, planes = segment_depth_image(read_nyu_depth(FRAMES / "NYU_depth.pgm"), NYU_DEPTH_K, seed=0)
    assert len(planes) >= 1 and 8 <= seg.n_segments <= 80


def test_segmenter_separates_objects_on_a_floor():
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(-3, 3, (20000, 2)), rng.normal(0, 0.003, 20000)]
    box = rng.uniform([-1.5, -0.5, 0.05], [-0.5, 0.5, 1.0], (4000, 3))
    ball = rng.normal(size=(3000, 3))
    ball = ball / np.linalg.norm(ball, axis=1, keepdims=True) * 0.4 + [1.5, 0.0, 0.6]
    seg, planes = segment_points(
        np.concatenate([floor, box, ball]), SegmenterConfig(n_planes=1, cluster_radius_m=0.15)
    )
    assert len(planes) == 1 and abs(abs(planes[0][0][2]) - 1) < 1e-3
    assert seg.n_segments == 2
    np.testing.assert_allclose(np.sort(seg.positions[:, 0]), [-1.0, 1.5], atol=0.1)


def test_missing_depth_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png"):
        read_depth_png(tmp_path / "nope.png")
