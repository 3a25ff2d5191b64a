"""COCO detection JSON: read into records, write from records (bbox = [x, y, w, h] pixels, 1-based category ids)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from datasets.detect.records import DetRecord, DetSet
from uavloc.errors import DataError
from uavloc.io_atomic import write_json_atomic


def to_coco_dict(
    records: Sequence[DetRecord], class_names: Sequence[str], image_root: Path | None = None
) -> dict:
    """A COCO ``instances`` dict; image ids are the records' ``image_id``, category ids 1..C."""
    images, annotations = [], []
    ann_id = 1
    for r in records:
        name = str(r.image.relative_to(image_root)) if image_root else str(r.image)
        images.append(
            {"id": int(r.image_id), "file_name": name, "width": int(r.width), "height": int(r.height)}
        )
        for box, c in zip(r.boxes.astype(np.float64), r.classes):
            w, h = float(box[2] - box[0]), float(box[3] - box[1])
            annotations.append(
                {"id": ann_id, "image_id": int(r.image_id), "category_id": int(c) + 1, "bbox": [float(box[0]), float(box[1]), w, h],
                 "area": w * h, "iscrowd": 0}
            )  # fmt: skip
            ann_id += 1
    categories = [{"id": i + 1, "name": n, "supercategory": "target"} for i, n in enumerate(class_names)]
    return {"images": images, "annotations": annotations, "categories": categories}


def write_coco(
    path: Path, records: Sequence[DetRecord], class_names: Sequence[str], image_root: Path
) -> Path:
    write_json_atomic(path, to_coco_dict(records, class_names, image_root), indent=None)
    return path


def read_coco(json_path: str | Path, image_root: str | Path | None = None) -> DetSet:
    """Records of a COCO JSON; file names resolve against ``image_root`` (default: the JSON's folder)."""
    json_path = Path(json_path)
    if not json_path.is_file():
        raise DataError(f"{json_path}: no such COCO annotation file; pass data.annotations=<instances.json>")
    try:
        data = json.loads(json_path.read_text())
        categories = sorted(data["categories"], key=lambda c: c["id"])
        images = data["images"]
        annotations = data.get("annotations", [])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise DataError(f"{json_path}: not a COCO detection JSON ({exc})") from None
    root = Path(image_root) if image_root else json_path.parent
    cat_index = {c["id"]: i for i, c in enumerate(categories)}
    by_image: dict[int, list[dict]] = {}
    for a in annotations:
        if a.get("iscrowd", 0):
            continue
        by_image.setdefault(a["image_id"], []).append(a)
    records = []
    for im in images:
        anns = by_image.get(im["id"], [])
        xywh = np.asarray([a["bbox"] for a in anns], dtype=np.float32).reshape(-1, 4)
        boxes = np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], 1)
        try:
            classes = np.asarray([cat_index[a["category_id"]] for a in anns], dtype=np.int64)
        except KeyError as exc:
            raise DataError(f"{json_path}: annotation with unknown category_id {exc}") from None
        path = root / im["file_name"]
        group = (
            Path(im["file_name"]).parts[0]
            if len(Path(im["file_name"]).parts) > 1
            else Path(im["file_name"]).stem
        )
        records.append(
            DetRecord(
                path, int(im["width"]), int(im["height"]), boxes, classes, group, image_id=int(im["id"])
            )
        )
    return DetSet(records, [str(c["name"]) for c in categories], {}, root)
