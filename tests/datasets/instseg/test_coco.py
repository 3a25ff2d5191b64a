"""COCO reading on the real labelme annotations: classes from the file, polygon and RLE masks, errors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from pycocotools import mask as mask_utils

from datasets.instseg.coco import CocoInstances, segmentation_to_mask
from uavloc.errors import DataError


@pytest.fixture(scope="module")
def labelme(shared_data):
    return CocoInstances(shared_data / "coco_labelme" / "annotations.json")


def test_classes_and_images_from_the_file(labelme):
    assert len(labelme) == 3
    # labelme writes a '_background_' category with id 0: not a class
    assert labelme.class_names[0] == "aeroplane" and "_background_" not in labelme.class_names
    assert len(labelme.class_names) == 20 and labelme.category_ids == list(range(1, 21))
    labelme.check_images_exist()
    n = sum(len(r.annotations) for r in labelme.images)
    assert n == 12


def test_polygons_match_opencv_fill(labelme):
    for index, rec in enumerate(labelme.images):
        targets = labelme.targets(index)
        assert targets["masks"].shape == (len(targets["labels"]), rec.height, rec.width)
        for ann, mask, label, box in zip(
            rec.annotations, targets["masks"], targets["labels"], targets["boxes"]
        ):
            ref = np.zeros((rec.height, rec.width), np.uint8)
            band = np.zeros_like(ref)
            for poly in ann["segmentation"]:
                pts = np.round(np.asarray(poly, np.float64).reshape(-1, 2)).astype(np.int32)
                cv2.fillPoly(ref, [pts], 1)
                cv2.polylines(band, [pts], True, 1, thickness=3)
            # the two rasterisers may differ only along the polygon's outline, never inside it
            differ = mask.astype(bool) != ref.astype(bool)
            assert not (differ & (band == 0)).any()
            assert (mask.astype(bool) & ref.astype(bool)).sum() > 0.85 * ref.sum()
            assert labelme.class_names[label - 1] == next(
                c["name"] for c in labelme.raw["categories"] if c["id"] == ann["category_id"]
            )
            x, y, w, h = ann["bbox"]
            np.testing.assert_allclose(box, [x, y, x + w, y + h])


def test_rle_forms_decode_to_the_same_mask(labelme):
    rec = labelme.images[0]
    poly = rec.annotations[0]["segmentation"]
    mask = segmentation_to_mask(poly, rec.height, rec.width)
    compressed = mask_utils.encode(np.asfortranarray(mask))
    as_text = {"size": compressed["size"], "counts": compressed["counts"].decode("ascii")}
    flat = mask.ravel(order="F")
    change = np.flatnonzero(np.diff(flat)) + 1
    runs = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
    uncompressed = {"size": [rec.height, rec.width], "counts": ([0] + runs) if flat[0] else runs}
    for seg in (compressed, as_text, uncompressed):
        np.testing.assert_array_equal(segmentation_to_mask(seg, rec.height, rec.width), mask)


def test_bad_files_are_one_line_errors(tmp_path, shared_data):
    with pytest.raises(DataError, match="not found"):
        CocoInstances(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(DataError, match="not valid JSON"):
        CocoInstances(bad)
    data = json.loads((shared_data / "coco_labelme" / "annotations.json").read_text())
    data["annotations"][0]["category_id"] = 99
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(data))
    with pytest.raises(DataError, match="category_id 99"):
        CocoInstances(wrong)
    ok = CocoInstances(shared_data / "coco_labelme" / "annotations.json", image_root=tmp_path)
    with pytest.raises(DataError, match="image\\(s\\) missing"):
        ok.check_images_exist()
