"""Detection formats: YOLO/COCO round trips, the real COCO sample, the Halmstad converter (split by clip)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from datasets.detect.coco_format import read_coco, to_coco_dict, write_coco
from datasets.detect.halmstad import CLASS_NAMES, read_labels_csv, split_clips
from datasets.detect.records import DetRecord, read_image_rgb
from datasets.detect.yolo_format import read_yolo, write_manifest, write_yolo_labels
from uavloc.errors import DataError


def _write_set(root: Path, n: int = 4) -> list[DetRecord]:
    rng = np.random.default_rng(0)
    records = []
    for i in range(n):
        clip = f"clip{i % 2}"
        path = root / "images" / clip / f"{i:03d}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), np.zeros((40, 60, 3), np.uint8))
        xy = rng.uniform(0, 30, (3, 2))
        boxes = np.concatenate([xy, xy + rng.uniform(2, 20, (3, 2))], 1)
        r = DetRecord(path, 60, 40, boxes, rng.integers(0, 2, 3), clip, image_id=i + 1)
        write_yolo_labels(root, r)
        records.append(r)
    return records


def test_yolo_round_trip_and_groups(tmp_path):
    written = _write_set(tmp_path)
    write_manifest(tmp_path, ["drone", "bird"])
    got = read_yolo(tmp_path)
    assert got.class_names == ["drone", "bird"] and len(got) == 4
    by_path = {r.image: r for r in got.records}
    for w in written:
        g = by_path[w.image.resolve()]
        assert (g.width, g.height) == (60, 40)
        assert np.allclose(g.boxes, w.boxes, atol=1e-3) and np.array_equal(g.classes, w.classes)
    assert sorted(set(got.groups())) == ["clip0", "clip1"]
    # Explicit split lists are honoured.
    write_manifest(
        tmp_path, ["drone", "bird"], {"train": ["images/clip0/000.png"], "val": ["images/clip1/001.png"]}
    )
    assert {k: len(v) for k, v in read_yolo(tmp_path).splits.items()} == {"train": 1, "val": 1}


def test_yolo_refuses_a_class_beyond_the_names_and_a_missing_manifest(tmp_path):
    _write_set(tmp_path)
    with pytest.raises(DataError, match="no data.yaml"):
        read_yolo(tmp_path)
    write_manifest(tmp_path, ["drone"])
    with pytest.raises(DataError, match="outside the 1 names"):
        read_yolo(tmp_path)


def test_coco_round_trip_matches_pycocotools(tmp_path):
    from pycocotools.coco import COCO

    records = _write_set(tmp_path)
    path = write_coco(tmp_path / "ann.json", records, ["drone", "bird"], tmp_path / "images")
    coco = COCO(str(path))
    assert len(coco.getAnnIds()) == 12 and [c["name"] for c in coco.loadCats(coco.getCatIds())] == [
        "drone",
        "bird",
    ]
    back = read_coco(path, tmp_path / "images")
    for w, g in zip(records, back.records):
        assert np.allclose(g.boxes, w.boxes, atol=1e-4) and np.array_equal(g.classes, w.classes)
    assert to_coco_dict(records, ["drone", "bird"])["annotations"][0]["category_id"] in (1, 2)


def test_reads_the_real_coco_sample(shared_data):
    from pycocotools.coco import COCO

    ann = shared_data / "coco_labelme" / "annotations.json"
    got = read_coco(ann, shared_data / "coco_labelme")
    coco = COCO(str(ann))
    assert len(got) == len(coco.getImgIds())
    assert sum(len(r.boxes) for r in got.records) == len(coco.getAnnIds(iscrowd=False))
    first = got.records[0]
    image = read_image_rgb(first.image)
    assert image.shape[:2] == (first.height, first.width)


def test_halmstad_labels_match_the_csv(shared_data):
    path = shared_data / "halmstad" / "labels" / "IR_DRONE_001_LABELS.csv"
    labels = read_labels_csv(path)
    with path.open() as f:
        rows = [r for r in csv.DictReader(f)]
    frame = int(rows[10]["frame"])
    x, y, w, h = (float(rows[10][k]) for k in ("x", "y", "width", "height"))
    boxes, classes = labels[frame]
    assert np.allclose(boxes[0], [x, y, x + w, y + h], atol=1e-3) and CLASS_NAMES[classes[0]] == "drone"
    assert sum(len(b) for b, _ in labels.values()) == len(rows)


def test_halmstad_converter_splits_by_clip_and_keeps_every_class(tiny_halmstad_root, shared_data):
    det = read_yolo(tiny_halmstad_root)
    manifest = (tiny_halmstad_root / "data.yaml").read_text()
    assert "split_by: clip" in manifest
    clips = {s: {det.records[i].group for i in idx} for s, idx in det.splits.items()}
    assert (
        not (clips["train"] & clips["val"])
        and not (clips["train"] & clips["test"])
        and not (clips["val"] & clips["test"])
    )
    for split in ("train", "val", "test"):  # stratified: every class in every split
        assert {c.split("_")[1].lower() for c in clips[split]} == set(CLASS_NAMES)
    # A converted frame's boxes are the CSV rows of that frame, in pixels.
    r = next(r for r in det.records if len(r.boxes))
    labels = read_labels_csv(shared_data / "halmstad" / "labels" / f"{r.group}_LABELS.csv")
    assert np.allclose(r.boxes, labels[int(r.image.stem)][0], atol=0.01)
    assert read_image_rgb(r.image).shape == (256, 320, 3)
    coco = json.loads((tiny_halmstad_root / "annotations_test.json").read_text())
    assert len(coco["images"]) == len(det.splits["test"])


def test_split_clips_is_deterministic_and_stratified():
    clips = [f"IR_{c}_{i:03d}" for c in ("DRONE", "BIRD") for i in range(1, 6)]
    a, b = split_clips(clips, (0.6, 0.2, 0.2), 0), split_clips(clips, (0.6, 0.2, 0.2), 0)
    assert a == b and sum(len(v) for v in a.values()) == 10
    assert all({c.split("_")[1] for c in v} == {"DRONE", "BIRD"} for v in a.values())
