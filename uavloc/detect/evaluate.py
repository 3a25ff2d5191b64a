"""Detection metrics: pycocotools mAP (overall, per class, per size bucket), P/R/F1 over confidence, confusion matrix.

Inputs are plain arrays, so the training task (``train.tasks.detect``), the Ultralytics side-by-side
benchmark and the runtime all score detections with the very same code. ``gt`` and ``pred`` rows:
``(image_id, class, x1, y1, x2, y2)`` and ``(image_id, class, x1, y1, x2, y2, score)``, pixels.
Size buckets are ranges of sqrt(box area) in pixels (COCO's own small/medium/large are the buckets
0-32, 32-96, 96+); pycocotools evaluates each bucket with its ``areaRng`` mechanism.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping, Sequence

import numpy as np

from uavloc.detect.nms import box_iou

DEFAULT_BUCKETS: dict[str, tuple[float, float]] = {
    "tiny": (0.0, 8.0),
    "small": (8.0, 16.0),
    "medium": (16.0, 32.0),
    "large": (32.0, 1e5),
    "coco_small": (0.0, 32.0),
}


def coco_map(
    gt: np.ndarray,
    pred: np.ndarray,
    image_ids: Sequence[int],
    class_names: Sequence[str],
    buckets: Mapping[str, Sequence[float]] | None = None,
    max_detections: int = 100,
) -> dict[str, float]:
    """mAP50 / mAP50-95 by pycocotools, overall, per class and per size bucket (NaN where there is no gt)."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    buckets = dict(DEFAULT_BUCKETS if buckets is None else buckets)
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 6)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 7)
    images = [{"id": int(i)} for i in sorted({int(i) for i in image_ids})]
    annotations = [
        {"id": k + 1, "image_id": int(r[0]), "category_id": int(r[1]) + 1, "iscrowd": 0,
         "bbox": [r[2], r[3], r[4] - r[2], r[5] - r[3]], "area": (r[4] - r[2]) * (r[5] - r[3])}
        for k, r in enumerate(gt)
    ]  # fmt: skip
    categories = [{"id": i + 1, "name": n} for i, n in enumerate(class_names)]
    metrics: dict[str, float] = {}
    if not len(gt):
        return {"mAP50": float("nan"), "mAP50_95": float("nan")}
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = {"images": images, "annotations": annotations, "categories": categories}
        coco_gt.createIndex()
        if len(pred):
            dets = [
                {"image_id": int(r[0]), "category_id": int(r[1]) + 1, "bbox": [r[2], r[3], r[4] - r[2], r[5] - r[3]], "score": float(r[6])}
                for r in pred
            ]  # fmt: skip
            coco_dt = coco_gt.loadRes(dets)
        else:
            coco_dt = COCO()
            coco_dt.dataset = {"images": images, "annotations": [], "categories": categories}
            coco_dt.createIndex()
        ev = COCOeval(coco_gt, coco_dt, "bbox")
        names = ["all", *buckets]
        ev.params.areaRng = [[0.0, 1e10]] + [[lo**2, hi**2] for lo, hi in buckets.values()]
        ev.params.areaRngLbl = names
        ev.params.maxDets = [max_detections]
        ev.evaluate()
        ev.accumulate()
    precision = ev.eval["precision"]  # [T, R, K, A, M]

    def mean_ap(p: np.ndarray) -> float:
        valid = p[p > -1]
        return float(valid.mean()) if valid.size else float("nan")

    metrics["mAP50_95"] = mean_ap(precision[:, :, :, 0, 0])
    metrics["mAP50"] = mean_ap(precision[0, :, :, 0, 0])
    metrics["mAP75"] = mean_ap(precision[5, :, :, 0, 0])
    for k, name in enumerate(class_names):
        metrics[f"mAP50_95/{name}"] = mean_ap(precision[:, :, k, 0, 0])
        metrics[f"mAP50/{name}"] = mean_ap(precision[0, :, k, 0, 0])
    for a, name in enumerate(names[1:], start=1):
        metrics[f"mAP50_95/size_{name}"] = mean_ap(precision[:, :, :, a, 0])
        metrics[f"mAP50/size_{name}"] = mean_ap(precision[0, :, :, a, 0])
    metrics["_pr_curves"] = precision[0, :, :, 0, 0]  # [101 recall points, K] at IoU 0.5 (for plots)
    return metrics


def match_predictions(gt: np.ndarray, pred: np.ndarray, iou_threshold: float = 0.5) -> np.ndarray:
    """True-positive flag of every prediction: greedy by score, one gt per prediction, same class."""
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 6)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 7)
    tp = np.zeros(len(pred), dtype=bool)
    if not len(pred) or not len(gt):
        return tp
    order = np.lexsort((-pred[:, 6], pred[:, 0]))
    gt_by_image = {int(i): np.flatnonzero(gt[:, 0] == i) for i in np.unique(gt[:, 0])}
    starts = np.flatnonzero(np.r_[True, np.diff(pred[order, 0]) != 0])
    for begin, end in zip(starts, np.r_[starts[1:], len(order)]):
        idx = order[begin:end]
        g = gt_by_image.get(int(pred[idx[0], 0]))
        if g is None:
            continue
        iou = box_iou(pred[idx, 2:6], gt[g, 2:6])
        iou[pred[idx, 1][:, None] != gt[g, 1][None, :]] = 0.0
        taken = np.zeros(len(g), dtype=bool)
        for row in range(len(idx)):  # per prediction of this image, best first
            cand = np.where(taken, -1.0, iou[row])
            j = int(cand.argmax())
            if cand[j] >= iou_threshold:
                taken[j] = True
                tp[idx[row]] = True
    return tp


def pr_f1_curves(
    gt: np.ndarray, pred: np.ndarray, iou_threshold: float = 0.5, n_points: int = 101
) -> dict[str, np.ndarray | float]:
    """Precision, recall and F1 over confidence thresholds (all classes pooled) and the best-F1 point."""
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 7)
    n_gt = len(np.asarray(gt).reshape(-1, 6))
    conf = np.linspace(0, 1, n_points)
    tp = match_predictions(gt, pred, iou_threshold)
    order = np.argsort(-pred[:, 6])
    scores, tps = pred[order, 6], tp[order]
    cum_tp = np.cumsum(tps)
    # Predictions kept at threshold c: those with score >= c (a prefix of the sorted list).
    kept = np.searchsorted(-scores, -conf, side="right")
    tp_at = np.where(kept > 0, cum_tp[np.maximum(kept - 1, 0)], 0) if len(scores) else np.zeros(n_points)
    precision = np.where(kept > 0, tp_at / np.maximum(kept, 1), 1.0)
    recall = tp_at / max(n_gt, 1)
    f1 = 2 * precision * recall / np.maximum(precision + recall, 1e-12)
    best = int(f1.argmax())
    return {
        "confidence": conf, "precision": precision, "recall": recall, "f1": f1,
        "best_conf": float(conf[best]), "best_f1": float(f1[best]),
        "best_precision": float(precision[best]), "best_recall": float(recall[best]),
    }  # fmt: skip


def confusion_matrix(
    gt: np.ndarray,
    pred: np.ndarray,
    n_classes: int,
    conf_threshold: float = 0.25,
    iou_threshold: float = 0.45,
) -> np.ndarray:
    """[C+1, C+1] counts, rows = predicted class (+ background), columns = true class (+ background)."""
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 6)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 7)
    pred = pred[pred[:, 6] >= conf_threshold]
    matrix = np.zeros((n_classes + 1, n_classes + 1), dtype=np.int64)
    bg = n_classes
    for image in np.union1d(np.unique(gt[:, 0]), np.unique(pred[:, 0])):
        g = gt[gt[:, 0] == image]
        p = pred[pred[:, 0] == image]
        p = p[np.argsort(-p[:, 6])]
        matched_g = np.zeros(len(g), dtype=bool)
        matched_p = np.zeros(len(p), dtype=bool)
        if len(g) and len(p):
            iou = box_iou(p[:, 2:6], g[:, 2:6])
            pairs = np.argwhere(iou > iou_threshold)
            pairs = pairs[np.argsort(-iou[pairs[:, 0], pairs[:, 1]])]
            for i, j in pairs:  # best-IoU pairs first, class-agnostic, one-to-one
                if not matched_p[i] and not matched_g[j]:
                    matched_p[i] = matched_g[j] = True
                    matrix[int(p[i, 1]), int(g[j, 1])] += 1
        np.add.at(matrix, (np.full((~matched_g).sum(), bg), g[~matched_g, 1].astype(int)), 1)
        np.add.at(matrix, (p[~matched_p, 1].astype(int), np.full((~matched_p).sum(), bg)), 1)
    return matrix
