"""COCO mAP wrapper: perfect and degraded predictions on the real labelme annotations, checked against COCOeval."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from datasets.instseg.coco import CocoInstances
from datasets.instseg.coco_eval import coco_map, predictions_to_coco


def _predictions(coco: CocoInstances, shift: int = 0, drop_every: int = 0):
    results = []
    for index, rec in enumerate(coco.images):
        t = coco.targets(index)
        masks = np.roll(t["masks"], shift, axis=2).astype(np.float32)
        boxes = t["boxes"] + np.array([shift, 0, shift, 0], np.float32)
        keep = np.ones(len(boxes), bool)
        if drop_every:
            keep[::drop_every] = False
        results += predictions_to_coco(rec.image_id, boxes[keep], t["labels"][keep], np.full(keep.sum(), 0.9),
                                       masks[keep, None], coco.category_ids)  # fmt: skip
    return results


def test_perfect_predictions_score_one(shared_data):
    coco = CocoInstances(shared_data / "coco_labelme" / "annotations.json")
    metrics = coco_map(coco.ground_truth(), _predictions(coco))
    for t in ("bbox", "segm"):
        assert metrics[f"{t}_mAP"] > 0.99 and metrics[f"{t}_mAP50"] > 0.99
    assert metrics["segm_AP/person"] > 0.99
    assert "segm_AP/cow" not in metrics  # no ground truth of that class in the file


def test_degraded_predictions_match_cocoeval(shared_data):
    coco = CocoInstances(shared_data / "coco_labelme" / "annotations.json")
    results = _predictions(coco, shift=12, drop_every=3)
    metrics = coco_map(coco.ground_truth(), results)
    assert 0.0 < metrics["segm_mAP"] < 0.9
    with contextlib.redirect_stdout(io.StringIO()):  # pycocotools directly on the file's content
        gt = COCO()
        gt.dataset = json.loads((shared_data / "coco_labelme" / "annotations.json").read_text())
        for k, ann in enumerate(gt.dataset["annotations"]):  # ids from 1 (id 0 would read as unmatched)
            ann["id"] = k + 1
        gt.createIndex()
        dt = gt.loadRes(results)
        for t in ("bbox", "segm"):
            ev = COCOeval(gt, dt, t)
            ev.evaluate()
            ev.accumulate()
            ev.summarize()
            assert abs(metrics[f"{t}_mAP"] - ev.stats[0]) < 1e-9
            assert abs(metrics[f"{t}_mAP75"] - ev.stats[2]) < 1e-9


def test_no_predictions_is_zero(shared_data):
    coco = CocoInstances(shared_data / "coco_labelme" / "annotations.json")
    assert coco_map(coco.ground_truth(), [])["segm_mAP"] == 0.0
