"""segmappy database I/O: public-layout sample, round trip, manifest, and one-line errors."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from uavloc.segments.segmappy_io import (
    MANIFEST_FILE,
    SEGMENTS_FILE,
    SegmentSet,
    make_manifest,
    read_segment_set,
    write_segment_set,
)

# Written by hand in the layout SegMatch exports (trailing spaces in positions/matches, no header).
PUBLIC_SEGMENTS = """\
7 0 1.0 2.0 3.0
7 0 1.5 2.5 3.5
7 1 1.1 2.1 3.1
9 0 -4.25 0.5 10
9 0 -4.0 0.75 10.5
9 0 -3.5 1.0 11
"""
PUBLIC_FEATURES = (  # SegMatch writes "name value " pairs, so every row ends in a space
    "7 0 linearity 0.5 planarity 0.25 n_points 2 \n"
    "7 1 linearity 0.4 planarity 0.3 n_points 1 \n"
    "9 0 linearity 0.9 planarity 0.05 n_points 3 \n"
)
PUBLIC_LABELS = "7 1\n9 0\n"
PUBLIC_POSITIONS = "7 0 1.25 2.25 3.25 \n9 0 -3.9 0.75 10.5 \n"
PUBLIC_MATCHES = "7 9 \n"


def _write(folder, **files):
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def _public(folder):
    return _write(
        folder,
        **{
            "segments_database.csv": PUBLIC_SEGMENTS,
            "features_database.csv": PUBLIC_FEATURES,
            "labels_database.csv": PUBLIC_LABELS,
            "positions_database.csv": PUBLIC_POSITIONS,
            "matches_database.csv": PUBLIC_MATCHES,
        },
    )


def test_reads_public_layout(tmp_path):
    seg = read_segment_set(_public(tmp_path / "db"))
    assert seg.n_segments == 3
    np.testing.assert_array_equal(seg.segment_ids, [7, 7, 9])
    np.testing.assert_array_equal(seg.duplicate_ids, [0, 1, 0])
    np.testing.assert_array_equal(seg.counts, [2, 1, 3])
    np.testing.assert_allclose(seg.segment(2), [[-4.25, 0.5, 10], [-4.0, 0.75, 10.5], [-3.5, 1.0, 11]])
    assert seg.feature_names == ["linearity", "planarity", "n_points"]
    np.testing.assert_allclose(seg.features[1], [0.4, 0.3, 1])
    np.testing.assert_array_equal(seg.segment_labels(), [1, 1, 0])
    np.testing.assert_allclose(seg.positions[0], [1.25, 2.25, 3.25])
    assert np.isnan(seg.positions[1]).all()  # (7, 1) has no position row
    assert [m.tolist() for m in seg.matches] == [[7, 9]]
    assert seg.manifest is None and seg.point_extra is None


def test_optional_files_missing_and_header_line(tmp_path):
    folder = _write(tmp_path / "db", **{SEGMENTS_FILE: "segment_id duplicate_id x y z\n" + PUBLIC_SEGMENTS})
    seg = read_segment_set(folder)
    assert seg.n_segments == 3 and len(seg.points) == 6  # the header row is not eaten as data
    assert seg.features is None and seg.positions is None and len(seg.labels) == 0 and seg.matches == []
    np.testing.assert_array_equal(seg.segment_labels(), [-1, -1, -1])


def test_old_layout_without_duplicate_ids(tmp_path):
    folder = _write(tmp_path / "db", **{SEGMENTS_FILE: "3 0 0 0\n3 1 0 0\n4 5 5 5\n"})
    seg = read_segment_set(folder)
    np.testing.assert_array_equal(seg.segment_ids, [3, 4])
    np.testing.assert_array_equal(seg.duplicate_ids, [0, 0])


def _random_set(rng, n_seg=20):
    counts = rng.integers(1, 50, n_seg)
    sid = np.repeat(np.arange(n_seg // 4), 4)[:n_seg] + 100
    did = np.tile(np.arange(4), n_seg)[:n_seg]
    return SegmentSet.from_list(
        [rng.normal(size=(c, 3)) * 10 for c in counts],
        sid,
        did,
        label_ids=np.unique(sid),
        labels=np.arange(len(np.unique(sid))) % 3,
        positions=rng.normal(size=(n_seg, 3)),
        features=rng.random((n_seg, 2)),
        feature_names=["linearity", "planarity"],
        matches=[np.array([100, 101]), np.array([102, 103, 104])],
        manifest=make_manifest(class_names=["a", "b", "c"], generator={"name": "test", "seed": 3}),
    )


def test_round_trip(tmp_path):
    seg = _random_set(np.random.default_rng(0))
    write_segment_set(tmp_path / "out", seg)
    back = read_segment_set(tmp_path / "out")
    np.testing.assert_allclose(back.points, seg.points, atol=5e-7)
    for name in ("offsets", "segment_ids", "duplicate_ids", "label_ids", "labels"):
        np.testing.assert_array_equal(getattr(back, name), getattr(seg, name))
    np.testing.assert_allclose(back.positions, seg.positions, atol=5e-7)
    np.testing.assert_allclose(back.features, seg.features, rtol=1e-8)
    assert back.feature_names == seg.feature_names
    assert [m.tolist() for m in back.matches] == [m.tolist() for m in seg.matches]
    assert back.manifest["counts"] == {"segments": 20, "points": int(seg.counts.sum()), "segment_ids": 5}
    assert back.manifest["class_names"] == ["a", "b", "c"] and back.manifest["generator"]["seed"] == 3
    # a second write replaces the files atomically and leaves no temporary files behind
    write_segment_set(tmp_path / "out", seg.select(np.arange(5)))
    assert read_segment_set(tmp_path / "out").n_segments == 5
    assert not [f for f in os.listdir(tmp_path / "out") if f.endswith(".tmp")]


def test_select_gathers_points(tmp_path):
    seg = _random_set(np.random.default_rng(1))
    sub = seg.select(np.array([5, 2]))
    np.testing.assert_array_equal(sub.segment(0), seg.segment(5))
    np.testing.assert_array_equal(sub.segment(1), seg.segment(2))
    np.testing.assert_array_equal(sub.segment_ids, seg.segment_ids[[5, 2]])


def _one_line(exc_info, *needles):
    msg = str(exc_info.value)
    assert "\n" not in msg and "fix" in msg
    for needle in needles:
        assert needle in msg


def test_missing_folder_and_file(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        read_segment_set(tmp_path / "nope")
    _one_line(e, "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError) as e:
        read_segment_set(tmp_path / "empty")
    _one_line(e, SEGMENTS_FILE)


def test_missing_folder_is_one_line_at_the_cli(tmp_path, capsys):
    """A DataError too, so `uavloc describe` prints its message (it printed 'None: no such file')."""
    from uavloc.cli import main
    from uavloc.errors import DataError

    with pytest.raises(DataError):
        read_segment_set(tmp_path / "nope")
    argv = [
        "describe",
        "--model",
        "unused.onnx",
        "--segments",
        str(tmp_path / "nope"),
        "--out",
        str(tmp_path / "d.npz"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"error: {tmp_path / 'nope'}: segment folder not found" in err


def test_malformed_row(tmp_path):
    folder = _write(tmp_path / "db", **{SEGMENTS_FILE: "1 0 1 2 3\n1 0 1 2\n"})
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, SEGMENTS_FILE, "malformed")
    folder = _write(tmp_path / "db2", **{SEGMENTS_FILE: "1 0 1 2 3\n1 0 1 abc 3\n"})
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, SEGMENTS_FILE)
    folder = _write(tmp_path / "db3", **{SEGMENTS_FILE: "1.5 0 1 2 3\n"})
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, "integer")


def test_id_collision_in_separate_blocks(tmp_path):
    folder = _write(tmp_path / "db", **{SEGMENTS_FILE: "1 0 0 0 0\n2 0 0 0 0\n1 0 1 1 1\n"})
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, SEGMENTS_FILE, "collision", "segment_id 1", "duplicate_id 0")


def test_features_with_inconsistent_names(tmp_path):
    folder = _public(tmp_path / "db")
    (folder / "features_database.csv").write_text("7 0 a 1 b 2\n7 1 a 1 c 2\n")
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, "features_database.csv")


@pytest.mark.parametrize(
    "patch, needle",
    [
        ({"format_version": 99}, "format_version"),
        ({"units": "mm"}, "units"),
        ({"class_names": "abc"}, "class_names"),
        ({"counts": {"points": 1}}, "counts.points"),
        ({"class_names": ["only_one"]}, "class_names"),  # label 1 has no name
    ],
)
def test_manifest_is_validated(tmp_path, patch, needle):
    folder = _public(tmp_path / "db")
    manifest = make_manifest(class_names=["x", "y"])
    manifest.update(patch)
    (folder / MANIFEST_FILE).write_text(json.dumps(manifest))
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, MANIFEST_FILE, needle)


def test_manifest_not_json(tmp_path):
    folder = _public(tmp_path / "db")
    (folder / MANIFEST_FILE).write_text("{not json")
    with pytest.raises(ValueError) as e:
        read_segment_set(folder)
    _one_line(e, MANIFEST_FILE)
