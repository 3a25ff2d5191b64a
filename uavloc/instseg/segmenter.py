"""The exported Mask R-CNN-lite in onnxruntime: one RGB image -> boxes, 0-based labels, scores, masks.

The graph (``python -m export experiment=maskrcnn_*``) resizes and normalises inside, so any image
size works; this wrapper converts uint8 HxWx3 to float [1, 3, H, W] in [0, 1], applies the
score threshold and pastes the kept detections' RoI mask probabilities into the image (graphs
exported with ``export_masks: image`` paste inside; their masks are only thresholded). A file of
another family is refused.

An image larger than the graph's test size (``min_size`` / ``max_size`` in its metadata) is
shrunk here first, with OpenCV's bilinear resize to the size torchvision's transform would pick,
and the boxes are scaled back: the graph then normalises the shrunk image instead of the whole
frame (the same bilinear sampling, on floats; ``resize_outside=False`` keeps
the in-graph resize; graphs exported with ``export_masks: image`` always keep it, since they paste
the masks at the size they are given).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from uavloc.errors import InputError
from uavloc.instseg.paste import paste_roi_masks
from uavloc.model import load

FAMILY = "maskrcnn"


@dataclass
class Detections:
    """One image's instances: boxes [n,4] x1 y1 x2 y2 px, labels [n] 0-based, scores [n], masks [n,H,W] bool."""

    boxes: np.ndarray
    labels: np.ndarray
    scores: np.ndarray
    masks: np.ndarray
    class_names: list[str]

    def __len__(self) -> int:
        return len(self.scores)

    @property
    def names(self) -> list[str]:
        return [self.class_names[int(k)] for k in self.labels]


class InstanceSegmenter:
    """``InstanceSegmenter("maskrcnn.onnx")(rgb)`` -> `Detections` (score >= ``score_threshold``;
    None: every detection the graph returns)."""

    def __init__(
        self,
        model_path: str | os.PathLike,
        score_threshold: float | None = 0.5,
        mask_threshold: float = 0.5,
        providers: Sequence[str] | None = None,
        intra_op_threads: int | None = None,
        spin: bool = True,
        resize_outside: bool = True,
    ):
        self.model = load(
            model_path, family=FAMILY, providers=providers, intra_op_threads=intra_op_threads, spin=spin
        )
        self.class_names = list(self.model.class_names)
        self.label_offset = int(self.model.metadata.preprocessing.get("label_offset", 1))
        # A graph exported with export.inference.score_thresh (recorded in its metadata) drops the
        # detections below it: a lower runtime threshold would silently return only what the graph
        # kept, so it is refused. None keeps whatever the graph returns (mAP evaluation).
        self.graph_score_threshold = float(self.model.metadata.preprocessing.get("score_thresh", 0.0))
        if score_threshold is not None and float(score_threshold) < self.graph_score_threshold - 1e-9:
            raise InputError(
                f"{model_path}: exported with score_thresh {self.graph_score_threshold:g}, so score_threshold "
                f"{float(score_threshold):g} cannot be applied; use >= {self.graph_score_threshold:g} or re-export "
                f"with export.inference.score_thresh={float(score_threshold):g}"
            )
        self.score_threshold = -1.0 if score_threshold is None else float(score_threshold)
        self.mask_threshold = float(mask_threshold)
        prep = self.model.metadata.preprocessing
        self.test_size = (int(prep["min_size"]), int(prep["max_size"])) if "min_size" in prep else None
        # only for graphs whose masks the runtime pastes (in-graph pasted masks come at the input's size)
        roi_masks = prep.get("masks", "image") == "roi"
        self.resize_outside = bool(resize_outside) and self.test_size is not None and roi_masks

    def _shrunk(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The image as float in [0, 1], at the graph's test size when it is larger, and the (x, y)
        factors back to the image's pixels."""
        x = rgb.astype(np.float32) * np.float32(1 / 255.0)
        h, w = rgb.shape[:2]
        scale = (
            min(self.test_size[0] / min(h, w), self.test_size[1] / max(h, w)) if self.resize_outside else 1.0
        )
        if scale >= 1.0:
            return x, np.ones(2, np.float32)
        nh, nw = int(h * scale), int(w * scale)  # torchvision: floor, with recompute_scale_factor
        # on floats: torch's bilinear to 1e-5 of a grey level (rounding to uint8 moved boxes by pixels)
        small = cv2.resize(x, (nw, nh), interpolation=cv2.INTER_LINEAR)
        return small, np.array([w / nw, h / nh], np.float32)

    def __call__(self, rgb: np.ndarray) -> Detections:
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise InputError(f"image must be RGB uint8 [H, W, 3], got {rgb.dtype} {rgb.shape}")
        if min(rgb.shape[:2]) < 16:
            raise InputError(
                f"image of {rgb.shape[1]}x{rgb.shape[0]} px is too small for the detector (>= 16 px)"
            )
        small, factor = self._shrunk(rgb)
        out = self.model.run(image=np.ascontiguousarray(small.transpose(2, 0, 1)[None]))
        keep = out["scores"] >= self.score_threshold
        boxes = out["boxes"][keep] * np.tile(factor, 2)
        if "roi_masks" in out:  # RoI-resolution masks: pasted here, only for the kept detections
            masks = paste_roi_masks(out["roi_masks"][keep], boxes, *rgb.shape[:2], self.mask_threshold)
        else:  # a graph exported with export_masks=image (torchvision's in-graph paste)
            masks = out["masks"][keep, 0] > self.mask_threshold
        return Detections(
            boxes=boxes.astype(np.float64),
            labels=out["labels"][keep].astype(np.int64) - self.label_offset,
            scores=out["scores"][keep].astype(np.float64),
            masks=masks,
            class_names=self.class_names,
        )
