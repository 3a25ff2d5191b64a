"""SegMap training segments from labelled RGB-D flights (``datasets/segmap/flights.py``) on rendered rooms."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
from pycocotools import mask as mask_utils

from datasets.segmap.flights import CocoInstanceMasks, instance_ids_by_iou, main, segments_of_flights
from uavloc.errors import DataError
from uavloc.geometry import invert
from uavloc.instseg.rgbd_io import read_intrinsics, read_poses
from uavloc.segments.segmappy_io import read_segment_set

SMALL = {"min_points": 30}  # the 160x120 rooms: the thesis's 900 raw points is for 640x480


def test_instance_ids_by_iou_against_pycocotools():
    rng = np.random.default_rng(0)
    gt = np.zeros((3, 40, 50), bool)
    gt[0, 2:20, 3:25], gt[1, 18:38, 20:48], gt[2, 5:12, 30:45] = True, True, True
    pred = np.stack([np.roll(gt[0], 2, axis=1), gt[1] & (rng.random((40, 50)) > 0.6), gt[2] | gt[0]])
    ids = np.array([7, 11, 13])
    rle = lambda m: mask_utils.encode(np.asfortranarray(m.astype(np.uint8)))  # noqa: E731
    iou = mask_utils.iou([rle(m) for m in pred], [rle(m) for m in gt], [0, 0, 0])
    want = np.where(iou.max(1) >= 0.5, ids[iou.argmax(1)], -1)
    np.testing.assert_array_equal(instance_ids_by_iou(pred, gt, ids), want)
    assert want.tolist()[:2] == [7, -1]  # a shifted mask keeps its instance, a thinned one loses it
    assert instance_ids_by_iou(pred[:0], gt, ids).shape == (0,)


def test_ground_truth_segments_land_on_their_instance_masks(tiny_indoor_root):
    """Each world-frame segment, projected back with its pose (cv2.projectPoints), falls inside the
    annotated mask of the instance whose identity it took; one room keeps one id across flights."""
    room = tiny_indoor_root
    flights = [room / "room000_mapping", room / "room000_testing", room / "room001_mapping"]
    found = segments_of_flights(flights, None, extraction=SMALL)
    seg = found.segments
    assert found.frames == 5 + 3 + 5 and seg.n_segments > 20 and found.class_names[0] == "Box"
    assert set(np.unique(seg.segment_ids)) == set(range(len(np.unique(seg.segment_ids))))
    # duplicate ids count the observations of each identity from 0
    for sid in np.unique(seg.segment_ids):
        np.testing.assert_array_equal(
            np.sort(seg.duplicate_ids[seg.segment_ids == sid]), np.arange((seg.segment_ids == sid).sum())
        )
    intr = read_intrinsics(flights[0] / "intrinsics.json")
    masks = {f.name: CocoInstanceMasks(f) for f in flights}
    poses = {(f.name, n): T for f in flights for _, n, T in zip(*read_poses(f / "poses.csv"))}
    key_of_sid: dict[int, tuple[str, int]] = {}
    inside = []
    for k, (flight, name) in enumerate(found.sources):
        m, _, _, ids = masks[flight][name]
        T_cw = invert(poses[flight, name])
        rvec, _ = cv2.Rodrigues(T_cw[:3, :3])
        uv, _ = cv2.projectPoints(seg.segment(k), rvec, T_cw[:3, 3], intr.camera.K, None)
        uv = np.rint(uv.reshape(-1, 2)).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < m.shape[2]) & (uv[:, 1] >= 0) & (uv[:, 1] < m.shape[1])
        hit = m[:, uv[ok, 1], uv[ok, 0]].mean(1)  # fraction of the points on each annotated mask
        key = (flight.split("_")[0], int(ids[hit.argmax()]))
        assert key_of_sid.setdefault(int(seg.segment_ids[k]), key) == key  # one id per (room, instance)
        inside.append(hit.max())
    assert np.median(inside) > 0.95 and np.min(inside) > 0.5
    assert len(set(key_of_sid.values())) == len(key_of_sid)
    assert {v[0] for v in key_of_sid.values()} == {"room000", "room001"}
    flight_of = np.array([f for f, _ in found.sources])
    both = set(seg.segment_ids[flight_of == "room000_mapping"]) & set(
        seg.segment_ids[flight_of == "room000_testing"]
    )
    assert both  # an instance seen in both flights of room000 keeps one segment_id


def test_cli_writes_a_segmappy_folder_the_reader_loads(tiny_indoor_root, tmp_path, capsys):
    out = tmp_path / "segs"
    args = [
        "--root",
        str(tiny_indoor_root),
        "--flights",
        "room000_mapping",
        "room002_mapping",
        "--out",
        str(out),
    ]
    assert main([*args, "--min-points", "30"]) == 0
    seg = read_segment_set(out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["frame"] == "world" and manifest["class_names"][0] == "Box"
    assert manifest["generator"]["flights"] == ["room000_mapping", "room002_mapping"]
    assert seg.n_segments == manifest["counts"]["segments"] > 0 and np.all(np.isfinite(seg.positions))
    assert len(seg.label_ids) == len(np.unique(seg.segment_ids))
    np.testing.assert_allclose(seg.positions[0], seg.segment(0).mean(0), atol=1e-5)
    assert "segments of" in capsys.readouterr().out


def test_bad_flights_are_one_line_errors(tiny_indoor_root, tmp_path, capsys):
    bad = tmp_path / "room000_mapping"
    shutil.copytree(tiny_indoor_root / "room000_mapping", bad)
    (bad / "annotations.json").unlink()
    with pytest.raises(DataError, match="annotations.json: missing"):
        segments_of_flights([bad])
    (bad / "annotations.json").write_text("{not json")
    with pytest.raises(DataError, match="not a COCO file"):
        segments_of_flights([bad])
    assert main(["--root", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "no flight folders" in capsys.readouterr().err
