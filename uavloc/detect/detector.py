"""The runtime detector: an exported ``yolo`` ONNX model + letterbox + numpy decode/NMS (+ optional tiling).

    from uavloc.detect import Detector
    det = Detector("det.onnx", conf_threshold=0.25)
    found = det.detect(image_rgb)          # Detections: boxes_xyxy [N,4] px, scores [N], classes [N]

The ONNX graph (``models.yolo.YoloDetector.export_module``) takes ``images`` float32 [B,3,H,W] in [0,1]
(RGB; H, W multiples of the model stride) and returns ``boxes`` [B,A,4] xyxy in input pixels and
``scores`` [B,A,C] class probabilities for every anchor point; NMS runs here in numpy.

``multi_label=True`` keeps every (anchor, class) pair above the threshold instead of each anchor's
best class: the protocol YOLO validators (Ultralytics' included) score mAP with, since a target whose
right class is only the runner-up still gets a ranked box of that class. A tracker or a PTZ loop
wants one box per target, so the default stays one class per anchor.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from uavloc.detect.nms import batched_nms
from uavloc.detect.preprocess import Letterbox, letterbox, to_nchw_float
from uavloc.detect.tiling import TileConfig, needs_tiling, tile_origins
from uavloc.detect.types import Detections
from uavloc.errors import InputError, ModelFileError

FAMILY = "yolo"


def decode(
    boxes: np.ndarray,
    scores: np.ndarray,
    conf_threshold: float,
    iou_threshold: float,
    max_detections: int = 300,
    max_candidates: int = 30000,
    agnostic: bool = False,
    multi_label: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One image's raw outputs (boxes [A,4], scores [A,C]) -> kept (boxes, scores, classes) after NMS.

    One candidate per anchor (its best class), or with ``multi_label`` one per (anchor, class) above
    ``conf_threshold``; at most ``max_candidates`` of the highest scores go into NMS.
    """
    if multi_label:
        anchor, cls = np.nonzero(scores >= conf_threshold)
        best = scores[anchor, cls]
    else:
        cls = scores.argmax(axis=1)
        best = np.take_along_axis(scores, cls[:, None], axis=1)[:, 0]
        anchor = np.flatnonzero(best >= conf_threshold)
        cls, best = cls[anchor], best[anchor]
    if len(best) > max_candidates:
        top = np.argpartition(-best, max_candidates)[:max_candidates]
        anchor, cls, best = anchor[top], cls[top], best[top]
    b, s, c = boxes[anchor], best, cls
    kept = batched_nms(b, s, c, iou_threshold, max_detections, agnostic=agnostic)
    return b[kept], s[kept], c[kept]


class Detector:
    """Runs a ``yolo`` ONNX model on RGB uint8 images; see the module docstring for the contract."""

    def __init__(
        self,
        model_path: str | os.PathLike,
        conf_threshold: float = 0.25,
        iou_threshold: float = 0.6,
        max_detections: int = 300,
        image_size: int | None = None,
        tiles: TileConfig | None = None,
        agnostic_nms: bool = False,
        multi_label: bool = False,
        providers: Sequence[str] | None = None,
        threads: int | None = None,
    ):
        from uavloc.model import load

        if not 0.0 <= float(conf_threshold) < 1.0:
            raise InputError(f"conf_threshold={conf_threshold}: must be in [0, 1) (e.g. 0.25)")
        if not 0.0 < float(iou_threshold) <= 1.0:
            raise InputError(f"iou_threshold={iou_threshold}: must be in (0, 1] (e.g. 0.6)")
        if int(max_detections) < 1:
            raise InputError(f"max_detections={max_detections}: must be >= 1")
        self.model = load(model_path, family=FAMILY, providers=providers, intra_op_threads=threads)
        pre = self.model.metadata.preprocessing
        self.stride = int(pre.get("stride", 32))
        spec = self.model.input_specs["images"]
        self.dynamic_hw = isinstance(spec.shape[2], str) or isinstance(spec.shape[3], str)
        trained = int(pre.get("image_size", 640))
        self.image_size = int(image_size or trained)
        if not self.dynamic_hw:
            fixed = (int(spec.shape[2]), int(spec.shape[3]))
            if image_size and (self.image_size, self.image_size) != fixed:
                raise InputError(f"{Path(model_path).name}: exported at a fixed {fixed}; drop image_size")
            self.image_size = fixed[0]
        if self.image_size % self.stride:
            raise InputError(f"image_size={self.image_size}: must be a multiple of the stride {self.stride}")
        self.pad_value = int(pre.get("pad_value", 114))
        self.conf_threshold = float(conf_threshold)
        self.iou_threshold = float(iou_threshold)
        self.max_detections = int(max_detections)
        self.tiles = tiles
        self.agnostic_nms = bool(agnostic_nms)
        self.multi_label = bool(multi_label)
        self.class_names = tuple(self.model.class_names)
        if not self.class_names:
            raise ModelFileError(f"{model_path}: the model carries no class names; re-export it")

    def __repr__(self) -> str:
        return f"Detector({self.model.path.name}, size={self.image_size}, classes={list(self.class_names)})"

    @staticmethod
    def _check_image(image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise InputError(
                f"detect: expected an RGB uint8 HxWx3 image, got {image.dtype} {list(image.shape)}; "
                "convert with cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)"
            )
        return image

    def _run(self, patches: list[np.ndarray]) -> list[Detections]:
        """Letterbox each patch, run them as one batch, decode + NMS each (boxes in patch pixels)."""
        boxed: list[np.ndarray] = []
        maps: list[Letterbox] = []
        for patch in patches:
            padded, lb = letterbox(patch, self.image_size, self.stride, auto=False, pad_value=self.pad_value)
            boxed.append(padded)
            maps.append(lb)
        out = self.model.run(images=to_nchw_float(boxed))
        results = []
        for i, lb in enumerate(maps):
            b, s, c = decode(
                out["boxes"][i], out["scores"][i], self.conf_threshold, self.iou_threshold,
                self.max_detections, agnostic=self.agnostic_nms, multi_label=self.multi_label,
            )  # fmt: skip
            results.append(Detections(lb.boxes_to_image(b), s, c, self.class_names))
        return results

    def detect(self, image_rgb: np.ndarray) -> Detections:
        """Detections of one RGB uint8 image, in its pixel coordinates (tiled when configured and large)."""
        image = self._check_image(image_rgb)
        h, w = image.shape[:2]
        if not needs_tiling(h, w, self.tiles):
            return self._run([image])[0]
        return self._detect_tiled(image)

    def detect_batch(self, images: Sequence[np.ndarray]) -> list[Detections]:
        """Detections of several images (one onnxruntime call when none needs tiling)."""
        images = [self._check_image(im) for im in images]
        if any(needs_tiling(*im.shape[:2], self.tiles) for im in images):
            return [self.detect(im) for im in images]
        return self._run(images) if images else []

    def _detect_tiled(self, image: np.ndarray) -> Detections:
        config = self.tiles
        assert config is not None
        h, w = image.shape[:2]
        origins = tile_origins(h, w, config)
        patches = [image[y : y + config.size, x : x + config.size] for x, y in origins]
        parts = []
        for start in range(0, len(patches), 8):  # bounded batch: memory stays flat on huge frames
            for (x, y), found in zip(origins[start : start + 8], self._run(patches[start : start + 8])):
                shifted = found.boxes_xyxy + np.array([x, y, x, y], dtype=np.float32)
                parts.append(Detections(shifted, found.scores, found.classes, self.class_names))
        if config.full_frame:
            parts.append(self._run([image])[0])
        merged = Detections.concatenate(parts)
        keep = batched_nms(
            merged.boxes_xyxy, merged.scores, merged.classes, config.merge_iou, self.max_detections,
            agnostic=self.agnostic_nms,
        )  # fmt: skip
        return merged[keep]
