"""Voxelisation against a slow float64 reference; PCA alignment about z and its invariance."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavloc.segments import preprocess_kernels as kernels
from uavloc.segments.preprocess import (
    SEGMAPPY_MIN_EXTENT_M,
    align_to_principal_axis,
    prepare_segments,
    voxelize,
)
from uavloc.segments.segmappy_io import flatten_segments, seg_index_from_offsets


def reference_voxelize(segment: np.ndarray, voxels, min_extent, center):
    """Obviously-correct segmappy "fit" voxelisation of one segment, one point at a time."""
    voxels = np.array(voxels)
    grid = np.zeros(tuple(voxels), dtype=np.float32)
    if len(segment) == 0:
        return grid, np.zeros(3)
    lo, hi = segment.min(axis=0), segment.max(axis=0)
    extent = hi - lo
    scale = np.maximum(extent, np.broadcast_to(min_extent, (3,)))
    rescaled = [(p - lo) / scale * (voxels - 1) for p in segment]
    if center == "mean":
        shift = (voxels - 1) / 2.0 - np.mean(rescaled, axis=0)
    elif center == "min_max":
        shift = (voxels - 1) / 2.0 - (extent / scale * (voxels - 1)) / 2.0
    else:
        shift = np.zeros(3)
    for q in rescaled:
        i, j, k = (int(np.floor(c)) for c in q + shift)
        if 0 <= i < voxels[0] and 0 <= j < voxels[1] and 0 <= k < voxels[2]:
            grid[i, j, k] = 1.0
    return grid, extent


def _segments(rng, n=12):
    out = []
    for s in range(n):
        size = rng.uniform(0.02, 8.0, 3)
        count = 0 if s == 3 else int(rng.integers(1, 400))  # one empty segment
        out.append(rng.random((count, 3)) * size + rng.normal(size=3) * 50)
    return out


@pytest.mark.parametrize("center", ["mean", "min_max", "none"])
@pytest.mark.parametrize("min_extent", [0.1, SEGMAPPY_MIN_EXTENT_M])
def test_voxelize_matches_reference(center, min_extent):
    rng = np.random.default_rng(0)
    segments = _segments(rng)
    points, offsets = flatten_segments(segments)
    seg_index = seg_index_from_offsets(offsets)
    grids, scales = voxelize(points, seg_index, len(segments), (32, 32, 16), min_extent, center)
    assert grids.shape == (12, 32, 32, 16) and grids.dtype == np.float32
    assert scales.shape == (12, 3) and scales.dtype == np.float32
    for s, seg in enumerate(segments):
        ref, extent = reference_voxelize(seg, (32, 32, 16), min_extent, center)
        np.testing.assert_array_equal(grids[s], ref)
        np.testing.assert_allclose(scales[s], extent, rtol=1e-6)
    assert set(np.unique(grids)) <= {0.0, 1.0}
    assert grids[3].sum() == 0 and np.all(scales[3] == 0)


def test_voxelize_unsorted_index_equals_sorted():
    rng = np.random.default_rng(1)
    points, offsets = flatten_segments(_segments(rng))
    seg_index = seg_index_from_offsets(offsets)
    perm = rng.permutation(len(points))
    a = voxelize(points, seg_index, 12)
    b = voxelize(points[perm], seg_index[perm], 12)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_voxel_axes_follow_xyz():
    # long in x, medium in y, flat in z: fit scaling fills x and y, z stays in the bottom voxel
    rng = np.random.default_rng(2)
    seg = rng.random((2000, 3)) * [10.0, 4.0, 0.05]
    grid, scales = voxelize(seg, np.zeros(len(seg), np.int64), 1, min_extent_m=1.0, center="none")
    occupied = np.argwhere(grid[0])
    assert occupied[:, 0].min() == 0 and occupied[:, 0].max() == 31
    assert occupied[:, 1].min() == 0 and occupied[:, 1].max() == 31
    assert occupied[:, 2].max() == 0  # 5 cm of the 1 m floor is 0.75 voxel widths
    np.testing.assert_allclose(scales[0], np.ptp(seg, axis=0), rtol=1e-6)


def _l_shape(rng, n=1500):
    a = rng.random((n, 3)) * [6.0, 0.4, 2.0]
    b = rng.random((n // 3, 3)) * [0.4, 2.5, 2.0]
    return np.concatenate([a, b])


def _rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_alignment_major_axis_is_x_and_skew_positive():
    rng = np.random.default_rng(3)
    seg = _l_shape(rng) @ _rot(0.7).T
    aligned, theta = align_to_principal_axis(seg, np.zeros(len(seg), np.int64))
    d = aligned - aligned.mean(axis=0)
    cov = np.cov(d[:, :2].T, bias=True)
    assert cov[0, 0] > cov[1, 1] and abs(cov[0, 1]) < 1e-9 * cov[0, 0]
    assert np.sum(d[:, 0] ** 3) >= 0
    np.testing.assert_allclose(aligned[:, 2], seg[:, 2])
    np.testing.assert_allclose(aligned.mean(axis=0), seg.mean(axis=0), atol=1e-9)
    # aligned = Rz(-theta)(p - c) + c
    c = seg.mean(axis=0)
    np.testing.assert_allclose((seg - c) @ _rot(-theta[0]).T + c, aligned, atol=1e-9)


def test_alignment_makes_grids_rotation_invariant():
    rng = np.random.default_rng(4)
    base = _l_shape(rng)
    angles = rng.uniform(-np.pi, np.pi, 8)
    shifts = rng.normal(size=(8, 3)) * 100
    segments = [base @ _rot(a).T + t for a, t in zip(angles, shifts)]
    grids, scales = prepare_segments(segments)
    for g in grids[1:]:
        assert np.array_equal(g, grids[0])  # asymmetric shape: the sign rule picks the same grid
    np.testing.assert_allclose(scales, np.broadcast_to(scales[0], scales.shape), rtol=1e-6)


def test_alignment_of_symmetric_shape_up_to_sign():
    rng = np.random.default_rng(5)
    base = rng.random((3000, 3)) * [5.0, 1.0, 2.0]  # symmetric box: skew ~ 0, either sign is fine
    segments = [base @ _rot(a).T for a in rng.uniform(-np.pi, np.pi, 6)]
    grids, _ = prepare_segments(segments)
    for g in grids[1:]:
        same = np.mean(g == grids[0])
        flipped = np.mean(g == grids[0][::-1, ::-1, :])
        assert max(same, flipped) > 0.99


def test_prepare_equals_manual_pipeline():
    rng = np.random.default_rng(6)
    segments = _segments(rng)
    points, offsets = flatten_segments(segments)
    index = seg_index_from_offsets(offsets)
    aligned, _ = align_to_principal_axis(points, index, len(segments))
    expect = voxelize(aligned, index, len(segments))
    got = prepare_segments(segments)
    np.testing.assert_array_equal(got[0], expect[0])
    np.testing.assert_array_equal(got[1], expect[1])


def test_bad_inputs():
    with pytest.raises(ValueError, match="points must be"):
        voxelize(np.zeros((4, 2)), np.zeros(4, np.int64), 1)
    with pytest.raises(ValueError, match="seg_index"):
        voxelize(np.zeros((4, 3)), np.array([0, 1, 2, 3]), 2)
    with pytest.raises(ValueError, match="center"):
        voxelize(np.zeros((4, 3)), np.zeros(4, np.int64), 1, center="median")


def test_runtime_modules_import_no_training_side():
    code = (
        "import sys, uavloc.segments.segmappy_io, uavloc.segments.preprocess, uavloc.segments.eigen_features; "
        "bad = [m for m in ('torch', 'datasets', 'models', 'train') if m in sys.modules]; "
        "sys.exit(f'imported {bad}' if bad else 0)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[3]
    )
    assert result.returncode == 0, result.stderr


@pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba not installed: only the numpy path exists")
@pytest.mark.parametrize("center", ["mean", "min_max", "none"])
def test_numba_passes_equal_the_numpy_path_on_a_real_frame(shared_data, monkeypatch, center):
    """The real TUM depth frame back-projected, cut into 24 image blocks as segments (one empty),
    shuffled: aligned points, angles, grids and scales bit-equal between the two paths."""
    from datasets.segmap.rgbd import TUM_K, read_depth_png

    depth = read_depth_png(shared_data / "rgbd_frames" / "TUM_depth.png")
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(np.float64)
    points = np.stack([(u - TUM_K[0, 2]) * z / TUM_K[0, 0], (v - TUM_K[1, 2]) * z / TUM_K[1, 1], z], 1)
    seg_index = (v // 80) * 8 + u // 80  # 6 x 8 blocks of 80 px
    seg_index[seg_index == 5] = 7  # segment 5 left empty
    order = np.random.default_rng(0).permutation(len(points))
    points, seg_index = points[order], seg_index[order]
    out = {}
    for use in (True, False):
        monkeypatch.setattr(kernels, "HAVE_NUMBA", use)
        aligned, theta = align_to_principal_axis(points, seg_index, 48)
        out[use] = (aligned, theta, *voxelize(aligned, seg_index, 48, (32, 32, 16), 0.1, center))
    for a, b in zip(out[True], out[False]):
        np.testing.assert_array_equal(a, b)
    assert out[True][2].sum() > 1000 and out[True][2][5].sum() == 0
