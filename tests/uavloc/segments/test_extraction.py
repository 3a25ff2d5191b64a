"""Segment extraction on the real TUM and NYU frames against an independent per-instance reference."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from datasets.segmap.rgbd import NYU_DEPTH_K, TUM_K, read_depth_png, read_nyu_depth
from uavloc.errors import InputError
from uavloc.geometry.rotations import so3_exp
from uavloc.segments import extraction, extraction_kernels
from uavloc.segments.extraction import (
    FEATURE_NAMES,
    ExtractionConfig,
    extract_segments,
    mask_centres,
    read_colours,
    write_segments,
)
from uavloc.segments.segmappy_io import read_segment_set

CLASSES = ["Box", "Building", "Computer", "Table", "Chair", "People", "Other"]
PATHS = ["numba", "numpy"] if extraction_kernels.HAVE_NUMBA else ["numpy"]


@pytest.fixture(params=PATHS)
def kernel_path(request, monkeypatch):
    """Runs a test on the numba kernels and on the numpy path of `extract_segments`."""
    if request.param == "numpy":
        monkeypatch.setattr(extraction_kernels, "HAVE_NUMBA", False)
    return request.param


def _masks(h: int, w: int) -> np.ndarray:
    """Four instance masks of different shapes (drawn with OpenCV, independent of the code under test)."""
    masks = np.zeros((4, h, w), np.uint8)
    cv2.rectangle(masks[0], (40, 60), (200, 220), 1, -1)
    cv2.circle(masks[1], (400, 250), 90, 1, -1)
    cv2.fillPoly(masks[2], [np.array([[300, 20], [620, 40], [560, 200], [320, 150]])], 1)
    cv2.rectangle(masks[3], (100, 300), (300, 470), 1, -1)
    return masks.astype(bool)


def _pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = so3_exp(rng.normal(size=3))
    T[:3, 3] = rng.normal(scale=3.0, size=3)
    return T


def _reference(mask, depth, K, T_wc, rgb, voxel, max_depth):
    """Float64 back-projection through K^-1 on homogeneous pixels and a dict-based voxel grid."""
    v, u = np.nonzero(mask)
    z = depth[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z >= 0.1) & (z <= max_depth)
    u, v, z = u[ok], v[ok], z[ok]
    rays = np.linalg.inv(K) @ np.vstack([u, v, np.ones_like(u)]).astype(np.float64)
    pc = (rays * z).T
    pw = (T_wc @ np.vstack([pc.T, np.ones(len(pc))]))[:3].T
    groups: dict[tuple, list[int]] = {}
    for i, key in enumerate(map(tuple, np.floor(pw / voxel).astype(np.int64))):
        groups.setdefault(key, []).append(i)
    keys = sorted(groups)
    pts = np.array([pw[groups[k]].mean(0) for k in keys])
    cols = np.array([rgb[v[groups[k]], u[groups[k]]].astype(float).mean(0) for k in keys])
    return pw, pts, cols


def _sorted(points, colours):
    order = np.lexsort(points.T[::-1])
    return points[order], colours[order]


@pytest.mark.parametrize("frame", ["TUM", "NYU"])
def test_real_frame_matches_independent_reference(shared_data, frame, kernel_path):
    root = shared_data / "rgbd_frames"
    if frame == "TUM":
        depth, K = read_depth_png(root / "TUM_depth.png"), TUM_K
        rgb = cv2.cvtColor(cv2.imread(str(root / "TUM_color.png")), cv2.COLOR_BGR2RGB)
    else:
        depth, K = read_nyu_depth(root / "NYU_depth.pgm"), NYU_DEPTH_K
        rgb = cv2.cvtColor(cv2.imread(str(root / "NYU_color.ppm")), cv2.COLOR_BGR2RGB)
    h, w = depth.shape
    assert rgb.shape == (h, w, 3)
    masks = _masks(h, w)
    labels = np.array([0, 2, 3, 6])
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    T_wc = _pose(1)
    config = ExtractionConfig(min_points=900, voxel_m=0.05, max_depth_m=10.0)
    segs = extract_segments(masks, labels, scores, depth, K, T_wc, rgb, config, CLASSES, timestamp_s=1.5)
    assert len(segs) >= 3
    for s in segs:
        raw, pts, cols = _reference(masks[s.instance], depth, K, T_wc, rgb, 0.05, 10.0)
        assert s.n_raw_points == len(raw) >= 900
        np.testing.assert_allclose(s.centroid_world, raw.mean(0), atol=1e-9)
        got_p, got_c = _sorted(s.points_world, s.colours)
        want_p, want_c = _sorted(pts, np.clip(np.rint(cols), 0, 255))
        np.testing.assert_allclose(got_p, want_p, atol=1e-9)
        np.testing.assert_array_equal(got_c, want_c.astype(np.uint8))
        vv, uu = np.nonzero(masks[s.instance])
        np.testing.assert_allclose(s.centre_px, [uu.mean(), vv.mean()], atol=1e-9)
        assert s.label_name == CLASSES[s.label] and s.timestamp_s == 1.5
        # voxel centroids stay inside the voxel grid: at most one voxel per 5 cm cell
        cells = np.floor(s.points_world / 0.05).astype(np.int64)
        assert len(np.unique(cells, axis=0)) == len(cells)


def test_pixel_stride_back_projects_the_sampled_grid(shared_data, kernel_path):
    """``pixel_stride=2`` equals the reference on the mask restricted to even rows and columns, and
    counts each sample for 4 raw points (the 900-point rule keeps its meaning)."""
    root = shared_data / "rgbd_frames"
    depth, K = read_depth_png(root / "TUM_depth.png"), TUM_K
    rgb = cv2.cvtColor(cv2.imread(str(root / "TUM_color.png")), cv2.COLOR_BGR2RGB)
    h, w = depth.shape
    masks = _masks(h, w)
    grid = np.zeros((h, w), bool)
    grid[::2, ::2] = True
    T_wc = _pose(2)
    cfg = ExtractionConfig(pixel_stride=2)
    segs = extract_segments(masks, [0, 2, 3, 6], None, depth, K, T_wc, rgb, cfg, CLASSES)
    assert len(segs) >= 3
    for s in segs:
        raw, pts, cols = _reference(masks[s.instance] & grid, depth, K, T_wc, rgb, 0.05, 10.0)
        assert s.n_raw_points == 4 * len(raw)
        np.testing.assert_allclose(s.centroid_world, raw.mean(0), atol=1e-9)
        got_p, got_c = _sorted(s.points_world, s.colours)
        want_p, want_c = _sorted(pts, np.clip(np.rint(cols), 0, 255))
        np.testing.assert_allclose(got_p, want_p, atol=1e-9)
        np.testing.assert_array_equal(got_c, want_c.astype(np.uint8))
    with pytest.raises(InputError, match="pixel_stride"):
        extract_segments(masks, [0, 2, 3, 6], None, depth, K, T_wc, rgb, ExtractionConfig(pixel_stride=0))


@pytest.mark.skipif(not extraction_kernels.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize(
    "stride, voxel, colour_mode", [(1, 0.05, "rgb"), (2, 0.05, "label"), (3, 0.0, "rgb")]
)
def test_numba_kernels_equal_the_numpy_path(shared_data, monkeypatch, stride, voxel, colour_mode):
    """Same segments, the same voxels (to the camera-to-world product's rounding; the kernels keep
    them in first-seen order), colours and counts; a voxel box over ``MAX_VOXEL_CELLS`` falls back
    to the numpy path."""
    root = shared_data / "rgbd_frames"
    depth, K = read_depth_png(root / "TUM_depth.png"), TUM_K
    rgb = cv2.cvtColor(cv2.imread(str(root / "TUM_color.png")), cv2.COLOR_BGR2RGB)
    masks = _masks(*depth.shape)
    cfg = ExtractionConfig(pixel_stride=stride, voxel_m=voxel, colour_mode=colour_mode, min_points=900)
    args = (masks, [0, 2, 3, 6], [0.9, 0.4, 0.8, 0.7], depth, K, _pose(3), rgb, cfg, CLASSES)
    fast = extract_segments(*args)
    monkeypatch.setattr(extraction_kernels, "HAVE_NUMBA", False)
    slow = extract_segments(*args)
    monkeypatch.undo()
    monkeypatch.setattr(extraction, "MAX_VOXEL_CELLS", 8)  # every box too large: the fallback
    fallback = extract_segments(*args)
    assert len(fast) == len(slow) == len(fallback) == 3  # the score-0.4 mask dropped
    assert [s.instance for s in slow] == [0, 2, 3]
    for a, b, c in zip(fast, slow, fallback):
        assert a.instance == b.instance == c.instance and a.n_raw_points == b.n_raw_points
        pa, ca = _sorted(a.points_world, a.colours)
        pb, cb = _sorted(b.points_world, b.colours)
        np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(ca, cb)
        np.testing.assert_allclose(a.centroid_world, b.centroid_world, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.centre_px, b.centre_px)
        if voxel:  # the fallback took the numpy path: bit-equal to it
            np.testing.assert_array_equal(c.points_world, b.points_world)


def test_filters_score_people_and_small(shared_data):
    depth = read_depth_png(shared_data / "rgbd_frames" / "TUM_depth.png")
    h, w = depth.shape
    masks = _masks(h, w)
    small = np.zeros((1, h, w), bool)
    small[200:210, 300:310] = True  # 100 pixels < 900 points
    masks = np.concatenate([masks, small])
    labels = np.array([0, 5, 3, 6, 0])  # instance 1 is People
    scores = np.array([0.9, 0.99, 0.49, 0.95, 0.99])  # instance 2 below 0.5
    segs = extract_segments(masks, labels, scores, depth, TUM_K, np.eye(4), None, class_names=CLASSES)
    assert [s.instance for s in segs] == [0, 3]
    # without an image the label palette colours the points
    assert len({tuple(c) for c in segs[0].colours}) == 1
    keep_people = ExtractionConfig(drop_classes=())
    segs = extract_segments(masks, labels, scores, depth, TUM_K, np.eye(4), None, keep_people, CLASSES)
    assert [s.instance for s in segs] == [0, 1, 3]
    assert extract_segments(masks[:0], labels[:0], scores[:0], depth, TUM_K, np.eye(4)) == []


def test_bad_inputs_are_one_line_errors():
    depth = np.ones((8, 10), np.float32)
    with pytest.raises(InputError, match="masks must be"):
        extract_segments(np.zeros((1, 8, 9), bool), [0], [1.0], depth, TUM_K, np.eye(4))
    with pytest.raises(InputError, match="one entry per mask"):
        extract_segments(np.zeros((2, 8, 10), bool), [0], [1.0], depth, TUM_K, np.eye(4))
    with pytest.raises(InputError, match="0-based"):
        extract_segments(np.zeros((1, 8, 10), bool), [7], [1.0], depth, TUM_K, np.eye(4), class_names=CLASSES)
    with pytest.raises(InputError, match="unknown extraction setting"):
        ExtractionConfig.from_dict({"voxel": 0.1})


def test_mask_centres_and_probability_masks():
    masks = np.zeros((2, 1, 6, 7), np.float32)
    masks[0, 0, 1:3, 2:6] = 0.9
    masks[1, 0, 4, 0] = 0.6
    depth = np.full((6, 7), 2.0, np.float32)
    segs = extract_segments(
        masks, [0, 1], [1, 1], depth, TUM_K, np.eye(4), config=ExtractionConfig(min_points=1, voxel_m=0)
    )
    np.testing.assert_allclose(segs[0].centre_px, [3.5, 1.5])
    np.testing.assert_allclose(segs[1].centre_px, [0.0, 4.0])
    assert len(segs[0].points_world) == 8
    np.testing.assert_allclose(mask_centres(masks[:, 0] > 0.5), [[3.5, 1.5], [0.0, 4.0]])


def test_write_segmappy_roundtrip(tmp_path, shared_data):
    depth = read_depth_png(shared_data / "rgbd_frames" / "TUM_depth.png")
    masks = _masks(*depth.shape)
    segs = extract_segments(masks, [0, 2, 3, 6], None, depth, TUM_K, _pose(3), None, class_names=CLASSES)
    segs2 = extract_segments(
        masks[:2], [0, 2], None, depth, TUM_K, _pose(4), None, class_names=CLASSES, frame_index=1
    )
    folder = write_segments(tmp_path / "segs", segs + segs2, CLASSES)
    back = read_segment_set(folder)
    assert back.n_segments == len(segs) + len(segs2)
    assert back.manifest["class_names"] == CLASSES
    np.testing.assert_array_equal(back.segment_labels(), [s.label for s in segs + segs2])
    np.testing.assert_allclose(back.positions, [s.centroid_world for s in segs + segs2], atol=1e-6)
    np.testing.assert_allclose(back.points, np.concatenate([s.points_world for s in segs + segs2]), atol=1e-6)
    assert back.feature_names == list(FEATURE_NAMES)
    np.testing.assert_allclose(back.features[:, 2:4], [s.centre_px for s in segs + segs2], atol=1e-6)
    np.testing.assert_array_equal(back.features[:, 4], [-1] * len(segs) + [1] * len(segs2))
    colours = read_colours(folder, back)
    np.testing.assert_array_equal(colours, np.concatenate([s.colours for s in segs + segs2]))
