"""COCO instance-segmentation reader: polygons, RLE (compressed or not) via pycocotools; classes from the file.

``CocoInstances(annotation_file, image_root)`` validates the file once (categories, image entries,
annotation references) with one-line `DataError`s naming the file and the fix, and gives per image
the targets torchvision's Mask R-CNN trains on: ``boxes`` [n,4] x1 y1 x2 y2 (pixels), ``labels``
[n] (1-based contiguous, 0 = background), ``masks`` [n,H,W] uint8, ``iscrowd`` [n], ``area`` [n].

Class names come from the file's ``categories`` sorted by id; a category named ``_background_`` or
``background`` (labelme exports one with id 0) is not a class. Category ids need not be contiguous:
``label = 1 + position in class_names``; ``category_ids[label - 1]`` maps back.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from uavloc.errors import DataError

BACKGROUND_NAMES = ("_background_", "background", "__background__")


@dataclass
class ImageRecord:
    """One image entry of the file and its annotations."""

    image_id: int
    path: Path
    width: int
    height: int
    annotations: list[dict[str, Any]]
    group: str  # what must not straddle splits: the image's sequence if the file says, else its id


def _load_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise DataError(f"{path}: COCO annotation file not found; fix: pass data.annotations=<file.json>")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc}); fix: re-export the annotations") from None
    for key in ("images", "annotations", "categories"):
        if not isinstance(data.get(key), list):
            raise DataError(
                f"{path}: no '{key}' list; fix: a COCO instances file needs images, annotations, categories"
            )
    return data


def segmentation_to_mask(segmentation: Any, height: int, width: int) -> np.ndarray:
    """A COCO ``segmentation`` (polygon list, uncompressed RLE or compressed RLE) -> uint8 mask [H, W]."""
    if isinstance(segmentation, list):  # polygons: one or several flat [x1, y1, x2, y2, ...]
        polygons = [p for p in segmentation if len(p) >= 6]
        if not polygons:
            return np.zeros((height, width), np.uint8)
        rle = mask_utils.merge(mask_utils.frPyObjects(polygons, height, width))
    elif isinstance(segmentation, dict) and isinstance(segmentation.get("counts"), list):
        rle = mask_utils.frPyObjects(segmentation, height, width)  # uncompressed RLE
    elif isinstance(segmentation, dict):
        rle = dict(segmentation)
        if isinstance(rle["counts"], str):
            rle["counts"] = rle["counts"].encode("ascii")
    else:
        raise ValueError(f"unknown segmentation of type {type(segmentation).__name__}")
    return mask_utils.decode(rle).astype(np.uint8)


class CocoInstances:
    """An instances JSON + the folder its ``file_name``s are relative to."""

    def __init__(self, annotation_file: str | os.PathLike, image_root: str | os.PathLike | None = None):
        self.annotation_file = Path(annotation_file)
        self.image_root = Path(image_root) if image_root else self.annotation_file.parent
        data = _load_json(self.annotation_file)
        self.raw = data
        categories = sorted(data["categories"], key=lambda c: int(c["id"]))
        categories = [c for c in categories if str(c.get("name", "")).lower() not in BACKGROUND_NAMES]
        if not categories:
            raise DataError(
                f"{self.annotation_file}: no categories besides background; fix: list the classes"
            )
        self.class_names = [str(c["name"]) for c in categories]
        self.category_ids = [int(c["id"]) for c in categories]
        label_of = {cid: i + 1 for i, cid in enumerate(self.category_ids)}
        by_image: dict[int, list[dict[str, Any]]] = {}
        for ann in data["annotations"]:
            cid = int(ann.get("category_id", -1))
            if cid not in label_of:
                raise DataError(
                    f"{self.annotation_file}: annotation {ann.get('id')} has category_id {cid}, "
                    f"which is not among the categories {self.category_ids}; fix the file"
                )
            by_image.setdefault(int(ann["image_id"]), []).append(ann)
        self.label_of = label_of
        self.images: list[ImageRecord] = []
        for entry in data["images"]:
            for key in ("id", "file_name", "height", "width"):
                if key not in entry:
                    raise DataError(
                        f"{self.annotation_file}: image entry {entry} has no '{key}'; fix the file"
                    )
            image_id = int(entry["id"])
            self.images.append(
                ImageRecord(
                    image_id=image_id,
                    path=self.image_root / entry["file_name"],
                    width=int(entry["width"]),
                    height=int(entry["height"]),
                    annotations=by_image.get(image_id, []),
                    group=str(entry.get("sequence", entry.get("video", image_id))),
                )
            )
        known = {r.image_id for r in self.images}
        orphan = sorted(set(by_image) - known)
        if orphan:
            raise DataError(
                f"{self.annotation_file}: annotations refer to unknown image ids {orphan[:5]}; fix the file"
            )

    def __len__(self) -> int:
        return len(self.images)

    def check_images_exist(self) -> None:
        """Refuse a file whose images are missing (one line naming the first and the root)."""
        missing = [r.path for r in self.images if not r.path.is_file()]
        if missing:
            raise DataError(
                f"{self.annotation_file}: {len(missing)} image(s) missing, e.g. {missing[0]}; "
                f"fix: set data.image_root to the folder the file_names are relative to"
            )

    def targets(self, index: int) -> dict[str, np.ndarray]:
        """Targets of image ``index`` at its stored size (numpy; the dataset turns them into tensors)."""
        rec = self.images[index]
        h, w = rec.height, rec.width
        masks, boxes, labels, crowd, area = [], [], [], [], []
        for ann in rec.annotations:
            try:
                m = segmentation_to_mask(ann.get("segmentation", []), h, w)
            except (ValueError, KeyError, TypeError) as exc:
                raise DataError(
                    f"{self.annotation_file}: annotation {ann.get('id')} has an unreadable segmentation ({exc}); fix the file"
                ) from None
            if "bbox" in ann and len(ann["bbox"]) == 4:
                x, y, bw, bh = (float(v) for v in ann["bbox"])
            else:
                ys, xs = np.nonzero(m)
                if len(xs) == 0:
                    continue
                x, y, bw, bh = xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
            if bw <= 1 or bh <= 1 or not m.any():
                continue  # degenerate instance: torchvision refuses zero-area boxes
            masks.append(m)
            boxes.append([x, y, x + bw, y + bh])
            labels.append(self.label_of[int(ann["category_id"])])
            crowd.append(int(ann.get("iscrowd", 0)))
            area.append(float(ann.get("area", m.sum())))
        return {
            "boxes": np.asarray(boxes, np.float32).reshape(-1, 4),
            "labels": np.asarray(labels, np.int64),
            "masks": np.stack(masks) if masks else np.zeros((0, h, w), np.uint8),
            "iscrowd": np.asarray(crowd, np.int64),
            "area": np.asarray(area, np.float32),
        }

    def ground_truth(self, image_ids: list[int] | None = None) -> dict[str, Any]:
        """The file's content restricted to ``image_ids`` (a pycocotools ground truth)."""
        keep = None if image_ids is None else set(int(i) for i in image_ids)
        images = [i for i in self.raw["images"] if keep is None or int(i["id"]) in keep]
        anns = [a for a in self.raw["annotations"] if keep is None or int(a["image_id"]) in keep]
        for k, a in enumerate(anns):
            a.setdefault("id", k + 1)
            a.setdefault("iscrowd", 0)
        return {"images": images, "annotations": anns, "categories": self.raw["categories"]}
