"""Segment augmentations: rotation about z, point drop, plane cut, jitter, and the batch pipeline."""

from __future__ import annotations

import numpy as np

from datasets.segmap.augment import (
    AugmentConfig,
    augment_batch,
    jitter,
    random_plane_cut,
    random_point_drop,
    random_rotation_z,
)


def _batch(rng, n=20):
    counts = rng.integers(20, 300, n)
    seg_index = np.repeat(np.arange(n), counts)
    points = rng.normal(size=(len(seg_index), 3)) * [3, 1, 2] + rng.normal(size=(n, 3))[seg_index] * 30
    return points, seg_index, counts


def test_rotation_about_z_keeps_centroid_shape_and_height():
    rng = np.random.default_rng(0)
    points, seg_index, _ = _batch(rng)
    out, angles = random_rotation_z(points, seg_index, np.random.default_rng(1), np.deg2rad(30))
    assert np.all(np.abs(angles) <= np.deg2rad(30))
    np.testing.assert_allclose(out[:, 2], points[:, 2])
    for s in range(20):
        a, b = points[seg_index == s], out[seg_index == s]
        np.testing.assert_allclose(b.mean(axis=0), a.mean(axis=0), atol=1e-9)
        c, si = np.cos(angles[s]), np.sin(angles[s])
        expect = (a - a.mean(axis=0)) @ np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]]).T + a.mean(axis=0)
        np.testing.assert_allclose(b, expect, atol=1e-9)


def test_point_drop_fraction_and_determinism():
    rng = np.random.default_rng(2)
    _, seg_index, counts = _batch(rng)
    keep = random_point_drop(seg_index, np.random.default_rng(3), 0.05, 0.3)
    kept = np.bincount(seg_index[keep], minlength=20)
    assert np.all(kept >= np.floor(counts * 0.7)) and np.all(kept <= counts - np.floor(counts * 0.05))
    np.testing.assert_array_equal(keep, random_point_drop(seg_index, np.random.default_rng(3), 0.05, 0.3))


def test_plane_cut_keeps_one_side_of_a_plane():
    rng = np.random.default_rng(4)
    points, seg_index, counts = _batch(rng)
    keep = random_plane_cut(points, seg_index, np.random.default_rng(5), 0.1, 0.5)
    kept = np.bincount(seg_index[keep], minlength=20)
    assert np.all(kept >= counts - np.floor(0.5 * counts)) and np.all(kept <= counts - np.floor(0.1 * counts))
    normals = np.random.default_rng(5).normal(size=(20, 3))  # the generator's first draw: the plane normals
    for s in range(20):
        h = points[seg_index == s] @ normals[s]
        k = keep[seg_index == s]
        assert h[k].max() <= h[~k].min()  # removed points all lie beyond the kept ones


def test_jitter_scale():
    out = jitter(np.zeros((20000, 3)), np.random.default_rng(6), 0.02)
    assert abs(out.std() - 0.02) < 1e-3


def test_augment_batch_keeps_every_segment():
    rng = np.random.default_rng(7)
    points, seg_index, counts = _batch(rng)
    config = AugmentConfig(jitter_sigma_m=0.01)
    out, out_index = augment_batch(points, seg_index, np.random.default_rng(8), config, 20)
    assert len(out) == len(out_index) < len(points)
    kept = np.bincount(out_index, minlength=20)
    assert np.all(kept >= 1) and np.all(kept >= 0.45 * counts - 1)
    again = augment_batch(points, seg_index, np.random.default_rng(8), config, 20)
    np.testing.assert_array_equal(out, again[0])
