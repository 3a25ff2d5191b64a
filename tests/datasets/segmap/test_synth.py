"""Synthetic segments: determinism, shards equal the unsharded run, merge, CLI, sensor visibility."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from datasets.segmap import synth
from datasets.segmap.synth import CLASS_NAMES, SynthConfig, merge_segment_shards, write_synth_segments
from datasets.synth.__main__ import main
from uavloc.segments.segmappy_io import read_segment_set

SMALL = SynthConfig(n_objects=14, views=3, seed=5, dense_samples=6000, points_max=600)
FILES = ("segments_database.csv", "labels_database.csv", "positions_database.csv", "features_database.csv")


def _bytes(folder):
    return {name: (folder / name).read_bytes() for name in FILES}


def test_same_seed_same_files(tmp_path):
    a = write_synth_segments(tmp_path / "a", SMALL)
    b = write_synth_segments(tmp_path / "b", SMALL)
    assert _bytes(a) == _bytes(b)
    c = write_synth_segments(tmp_path / "c", replace(SMALL, seed=6))
    assert _bytes(c)["segments_database.csv"] != _bytes(a)["segments_database.csv"]


def test_content_is_a_valid_segment_set(tmp_path):
    seg = read_segment_set(write_synth_segments(tmp_path / "s", SMALL))
    assert seg.manifest["class_names"] == list(CLASS_NAMES)
    assert seg.manifest["units"] == "m" and seg.manifest["generator"]["seed"] == 5
    np.testing.assert_array_equal(np.unique(seg.segment_ids), np.arange(14))
    assert np.all(np.bincount(seg.segment_ids) <= 3) and seg.n_segments >= 14 * 3 - 2
    assert np.all(seg.counts >= 1) and np.median(seg.counts) >= SMALL.min_points
    labels = seg.segment_labels()
    assert labels.min() >= 0 and labels.max() < len(CLASS_NAMES)
    np.testing.assert_allclose(seg.positions[0], seg.segment(0).mean(axis=0), atol=2e-6)
    assert np.isfinite(seg.features).all() and len(seg.feature_names) == 7
    # views of one object differ (different viewpoints, noise)
    first = np.flatnonzero(seg.segment_ids == 0)
    assert len({len(seg.segment(i)) for i in first}) > 1 or not np.allclose(
        seg.segment(first[0]), seg.segment(first[1])
    )


def test_shards_equal_unsharded_and_merge(tmp_path):
    whole = read_segment_set(write_synth_segments(tmp_path / "whole", SMALL))
    for i in range(3):
        write_synth_segments(tmp_path / "sh", SMALL, (i, 3))
    shard1 = read_segment_set(tmp_path / "sh" / "shard_1_of_3")
    assert set(shard1.segment_ids.tolist()) == set(range(1, 14, 3))
    merged = read_segment_set(merge_segment_shards(sorted((tmp_path / "sh").iterdir()), tmp_path / "merged"))
    order = np.lexsort((merged.duplicate_ids, merged.segment_ids))
    merged = merged.select(order)
    np.testing.assert_array_equal(merged.segment_ids, whole.segment_ids)
    np.testing.assert_array_equal(merged.duplicate_ids, whole.duplicate_ids)
    np.testing.assert_array_equal(merged.offsets, whole.offsets)
    np.testing.assert_array_equal(merged.points, whole.points)
    np.testing.assert_array_equal(np.sort(merged.label_ids), whole.label_ids)
    assert merged.manifest["counts"] == whole.manifest["counts"]
    assert merged.manifest["siblings"] == whole.manifest["siblings"]
    assert "shard" not in merged.manifest


def test_merge_refuses_incomplete_or_mixed(tmp_path):
    for i in range(2):
        write_synth_segments(tmp_path / "sh", SMALL, (i, 3))
    with pytest.raises(ValueError, match="missing"):
        merge_segment_shards(sorted((tmp_path / "sh").iterdir()), tmp_path / "m")
    other = write_synth_segments(tmp_path / "other", replace(SMALL, seed=9), (2, 3))
    with pytest.raises(ValueError, match="generator differs"):
        merge_segment_shards([*sorted((tmp_path / "sh").iterdir()), other], tmp_path / "m")
    with pytest.raises(FileNotFoundError, match="manifest"):
        merge_segment_shards([tmp_path / "nothing"], tmp_path / "m")


def test_cli(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["segments", "--out", str(out), "--n-objects", "4", "--views", "2", "--seed", "1"]
    assert main([*args, "--shard", "0/2"]) == 0 and main([*args, "--shard", "1/2"]) == 0
    dirs = [str(out / "shard_0_of_2"), str(out / "shard_1_of_2")]
    assert main(["merge-segments", *dirs, "--out", str(tmp_path / "merged")]) == 0
    manifest = json.loads((tmp_path / "merged" / "manifest.json").read_text())
    assert manifest["counts"]["segment_ids"] == 4
    assert main([*args, "--shard", "2/2"]) == 2
    assert "shard" in capsys.readouterr().err


def _two_walls():
    """A 4 x 4 m wall at x = 0 hiding a 2 x 2 m wall at x = 2 from a sensor on the -x side."""
    tris, normals = [], []
    for prim in (synth._box(0.2, 4, 4), synth._moved(synth._box(0.2, 2, 2), shift=(2, 0, 1))):
        t, centre, _ = prim
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n = np.where((np.einsum("ij,ij->i", n, t.mean(axis=1) - centre) < 0)[:, None], -n, n)
        tris.append(t)
        normals.append(n)
    return np.concatenate(tris), np.concatenate(normals)


def test_sensor_does_not_see_hidden_surfaces():
    tris, normals = _two_walls()
    rng = np.random.default_rng(0)
    dense, dense_n = synth.sample_surface(tris, normals, np.zeros(len(tris)), 40000, rng)
    for distance in (3.0, 10.0, 20.0):
        scan = synth.observe(dense, dense_n, np.array([-distance, 0.3, 2.0]), 1500, 0.0, rng)
        assert len(scan) > 500
        assert np.all(scan[:, 0] < 0.5)  # nothing of the rear wall, nothing of the far face
        assert np.all(scan[:, 0] < -0.05)  # only the face turned to the sensor


def test_sibling_is_a_rescaled_copy():
    config = SynthConfig(seed=0, sibling_probability=1.0)
    a, b = synth.object_params(config, 3), synth.object_params(replace(config, sibling_probability=0.0), 2)
    assert a["sibling_of"] == 2 and a["category"] == b["category"]
    ratios = [
        a["params"][k] / b["params"][k]
        for k in b["params"]
        if isinstance(b["params"][k], float) and b["params"][k]
    ]
    assert all(0.8 <= r <= 1.25 for r in ratios)
