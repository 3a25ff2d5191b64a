"""COCO bbox and segm mAP / mAP50 / mAP75 and per-class AP with pycocotools (the reference implementation).

``predictions_to_coco`` turns Mask R-CNN outputs (boxes x1y1x2y2, 1-based labels, scores, mask
probabilities) into COCO result entries with compressed RLE masks; ``coco_map`` scores a list of
them against a COCO ground-truth dict. Used by the Lightning task, the benchmarks and the ONNX
parity check by mAP.
"""

from __future__ import annotations

import contextlib
import copy
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

IOU_TYPES = ("bbox", "segm")


def encode_masks(masks: np.ndarray) -> list[dict[str, Any]]:
    """Binary masks [n, H, W] -> compressed RLEs with str counts (JSON-ready)."""
    masks = np.asfortranarray(np.asarray(masks, dtype=np.uint8).transpose(1, 2, 0))
    rles = mask_utils.encode(masks) if masks.shape[2] else []
    for rle in rles:
        rle["counts"] = rle["counts"].decode("ascii")
    return list(rles)


def predictions_to_coco(
    image_id: int,
    boxes: np.ndarray,
    labels: np.ndarray,
    scores: np.ndarray,
    masks: np.ndarray,
    category_ids: Sequence[int],
    mask_threshold: float = 0.5,
) -> list[dict[str, Any]]:
    """One image's detections as COCO results (``category_ids[label - 1]``; masks [n,1,H,W] or [n,H,W])."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    masks = np.asarray(masks)
    if masks.ndim == 4:
        masks = masks[:, 0]
    binary = masks > mask_threshold if masks.dtype != bool else masks
    rles = encode_masks(binary)
    cats = np.asarray(category_ids, dtype=np.int64)
    out = []
    for box, label, score, rle in zip(boxes, np.asarray(labels), np.asarray(scores), rles):
        x1, y1, x2, y2 = (float(v) for v in box)
        out.append(
            {
                "image_id": int(image_id),
                "category_id": int(cats[int(label) - 1]),
                "bbox": [x1, y1, x2 - x1, y2 - y1],
                "score": float(score),
                "segmentation": rle,
            }
        )
    return out


def _empty_metrics(names: Sequence[str]) -> dict[str, float]:
    metrics = {
        f"{t}_{k}": 0.0 for t in IOU_TYPES for k in ("mAP", "mAP50", "mAP75", "mAP_s", "mAP_m", "mAP_l")
    }
    metrics.update({f"{t}_AP/{n}": 0.0 for t in IOU_TYPES for n in names})
    return metrics


def coco_map(ground_truth: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, float]:
    """``{bbox,segm}_{mAP,mAP50,mAP75,mAP_s,mAP_m,mAP_l}`` and ``{bbox,segm}_AP/<class>`` (0..1).

    Classes without ground truth in the set are left out of the per-class entries (COCO: -1).
    Annotation ids are renumbered from 1: pycocotools treats a matched ground truth of id 0 (labelme
    writes one) as unmatched.
    """
    categories = sorted(ground_truth["categories"], key=lambda c: c["id"])
    gt_cats = {a["category_id"] for a in ground_truth["annotations"]}
    names = [c["name"] for c in categories if c["id"] in gt_cats]
    if not results or not ground_truth["annotations"]:
        return _empty_metrics(names)
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO()
        gt.dataset = copy.deepcopy(ground_truth)
        for k, ann in enumerate(gt.dataset["annotations"]):  # COCOeval reads a matched gt id 0 as "no match"
            ann["id"] = k + 1
            ann.setdefault("iscrowd", 0)
        gt.createIndex()
        dt = gt.loadRes(copy.deepcopy(results))
        metrics: dict[str, float] = {}
        for iou_type in IOU_TYPES:
            ev = COCOeval(gt, dt, iou_type)
            ev.params.imgIds = sorted(gt.getImgIds())
            ev.evaluate()
            ev.accumulate()
            ev.summarize()
            s = np.maximum(ev.stats, 0.0)
            for k, i in (("mAP", 0), ("mAP50", 1), ("mAP75", 2), ("mAP_s", 3), ("mAP_m", 4), ("mAP_l", 5)):
                metrics[f"{iou_type}_{k}"] = float(s[i])
            precision = ev.eval["precision"][:, :, :, 0, -1]  # [T, R, K] area all, maxDets 100
            for k, cat_id in enumerate(ev.params.catIds):
                p = precision[:, :, k]
                if cat_id in gt_cats:
                    name = gt.cats[cat_id]["name"]
                    metrics[f"{iou_type}_AP/{name}"] = float(p[p > -1].mean()) if (p > -1).any() else 0.0
    return metrics
