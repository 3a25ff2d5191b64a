"""Detection metrics: our pycocotools wrapper against COCOeval's own summary, matching, curves, confusion."""

from __future__ import annotations

import contextlib
import io

import numpy as np

from uavloc.detect.evaluate import coco_map, confusion_matrix, match_predictions, pr_f1_curves


def _scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    gt, pred = [], []
    for image in range(1, 21):
        for _ in range(rng.integers(1, 4)):
            side = rng.choice([5.0, 12.0, 40.0, 120.0])
            x, y = rng.uniform(0, 400, 2)
            c = int(rng.integers(0, 3))
            gt.append([image, c, x, y, x + side, y + side * rng.uniform(0.6, 1.2)])
            if rng.random() < 0.8:  # a noisy detection of it
                j = rng.normal(0, side * 0.1, 4)
                pred.append(
                    [
                        image,
                        c if rng.random() < 0.9 else (c + 1) % 3,
                        *(np.array(gt[-1][2:]) + j),
                        rng.uniform(0.3, 1),
                    ]
                )
        for _ in range(rng.integers(0, 2)):  # false positives
            x, y = rng.uniform(0, 400, 2)
            pred.append([image, int(rng.integers(0, 3)), x, y, x + 10, y + 10, rng.uniform(0, 0.6)])
    return np.array(gt), np.array(pred)


def test_overall_and_coco_size_map_equal_cocoeval_summarize():
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    gt, pred = _scene()
    names = ["drone", "bird", "airplane"]
    buckets = {"small": (0, 32), "medium": (32, 96), "large": (96, 1e5)}
    ours = coco_map(gt, pred, range(1, 21), names, buckets)
    # Reference: stock COCOeval on the same boxes, its own summarize().
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = {
            "images": [{"id": i} for i in range(1, 21)],
            "categories": [{"id": i + 1, "name": n} for i, n in enumerate(names)],
            "annotations": [
                {"id": k + 1, "image_id": int(r[0]), "category_id": int(r[1]) + 1, "iscrowd": 0,
                 "bbox": [r[2], r[3], r[4] - r[2], r[5] - r[3]], "area": (r[4] - r[2]) * (r[5] - r[3])}
                for k, r in enumerate(gt)
            ],
        }  # fmt: skip
        coco_gt.createIndex()
        dt = coco_gt.loadRes(
            [
                {
                    "image_id": int(r[0]),
                    "category_id": int(r[1]) + 1,
                    "bbox": [r[2], r[3], r[4] - r[2], r[5] - r[3]],
                    "score": r[6],
                }
                for r in pred
            ]
        )
        ev = COCOeval(coco_gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    stats = ev.stats  # AP, AP50, AP75, APs, APm, APl at maxDets=100
    assert (
        np.isclose(ours["mAP50_95"], stats[0])
        and np.isclose(ours["mAP50"], stats[1])
        and np.isclose(ours["mAP75"], stats[2])
    )
    assert np.isclose(ours["mAP50_95/size_small"], stats[3]) and np.isclose(
        ours["mAP50_95/size_medium"], stats[4]
    )
    assert np.isclose(ours["mAP50_95/size_large"], stats[5])
    per_class = [ours[f"mAP50_95/{n}"] for n in names]
    assert np.isclose(np.mean(per_class), ours["mAP50_95"])


def test_perfect_detections_score_one_and_none_score_zero():
    gt, _ = _scene(1)
    perfect = np.concatenate([gt, np.ones((len(gt), 1))], 1)
    m = coco_map(gt, perfect, range(1, 21), ["a", "b", "c"])
    assert np.isclose(m["mAP50_95"], 1.0) and np.isclose(m["mAP50"], 1.0)
    assert coco_map(gt, np.zeros((0, 7)), range(1, 21), ["a", "b", "c"])["mAP50"] == 0.0
    curves = pr_f1_curves(gt, perfect)
    assert curves["best_f1"] == 1.0 and curves["best_precision"] == 1.0 and curves["best_recall"] == 1.0


def test_matching_is_one_to_one_and_class_aware():
    gt = np.array([[1, 0, 0, 0, 10, 10]])
    pred = np.array([[1, 0, 0, 0, 10, 10, 0.9], [1, 0, 1, 1, 10, 10, 0.8], [1, 1, 0, 0, 10, 10, 0.95]])
    assert match_predictions(gt, pred).tolist() == [True, False, False]
    curves = pr_f1_curves(gt, pred)
    i = np.searchsorted(curves["confidence"], 0.85)
    assert np.isclose(curves["precision"][i], 0.5) and np.isclose(curves["recall"][i], 1.0)


def test_confusion_matrix_counts_misclassifications_and_background():
    gt = np.array([[1, 0, 0, 0, 10, 10], [1, 1, 50, 50, 60, 60], [2, 1, 0, 0, 5, 5]])
    pred = np.array(
        [
            [1, 0, 0, 0, 10, 10, 0.9],
            [1, 0, 50, 50, 60, 60, 0.8],
            [2, 2, 100, 100, 110, 110, 0.7],
            [2, 2, 0, 0, 5, 5, 0.1],
        ]
    )
    m = confusion_matrix(gt, pred, 3, conf_threshold=0.25)
    assert m[0, 0] == 1 and m[0, 1] == 1  # a bird predicted as a drone
    assert m[3, 1] == 1 and m[2, 3] == 1  # the missed bird, the false airplane
    assert m.sum() == 4
