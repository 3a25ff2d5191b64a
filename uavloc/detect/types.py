"""The detector's result type, shared by the runtime, the tracker (uavloc.tracking) and the MOT files.

Box convention (COCO/YOLO, continuous): the image spans ``[0, W] x [0, H]``; the pixel whose centre is
the project's integer pixel (i, j) (DESIGN.md) covers ``[i, i+1] x [j, j+1]`` in box coordinates.
``Detections.centers_px()`` converts box centres to the project's pixel-centre convention (minus 0.5),
which is what the geometry code (undistortion, triangulation, PTZ) expects.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavloc.errors import InputError


@dataclass(frozen=True)
class Detections:
    """Boxes of one image: ``boxes_xyxy`` float32 [N,4] pixels, ``scores`` float32 [N], ``classes`` int64 [N]."""

    boxes_xyxy: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    class_names: Sequence[str] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes_xyxy, dtype=np.float32).reshape(-1, 4)
        scores = np.asarray(self.scores, dtype=np.float32).reshape(-1)
        classes = np.asarray(self.classes, dtype=np.int64).reshape(-1)
        if not (len(boxes) == len(scores) == len(classes)):
            raise InputError(
                f"Detections: {len(boxes)} boxes, {len(scores)} scores and {len(classes)} classes must agree"
            )
        object.__setattr__(self, "boxes_xyxy", boxes)
        object.__setattr__(self, "scores", scores)
        object.__setattr__(self, "classes", classes)
        object.__setattr__(self, "class_names", tuple(self.class_names))

    @classmethod
    def empty(cls, class_names: Sequence[str] = ()) -> Detections:
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64), class_names)

    def __len__(self) -> int:
        return len(self.scores)

    def __getitem__(self, index: np.ndarray | slice | int) -> Detections:
        """Subset by a boolean mask, an index array or a slice (an int keeps one detection)."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return Detections(self.boxes_xyxy[index], self.scores[index], self.classes[index], self.class_names)

    @property
    def boxes_xywh(self) -> np.ndarray:
        """[N,4] left, top, width, height (the MOT/COCO layout)."""
        b = self.boxes_xyxy
        return np.concatenate([b[:, :2], b[:, 2:] - b[:, :2]], axis=1)

    def centers_px(self) -> np.ndarray:
        """[N,2] box centres in the project's pixel convention (first pixel's centre is (0, 0))."""
        return 0.5 * (self.boxes_xyxy[:, :2] + self.boxes_xyxy[:, 2:]) - 0.5

    def names(self) -> list[str]:
        """Class name of every detection (the index as text when the model carries no names)."""
        return [self.class_names[c] if c < len(self.class_names) else str(c) for c in self.classes]

    def filter(self, min_score: float = 0.0, classes: Sequence[int] | None = None) -> Detections:
        keep = self.scores >= min_score
        if classes is not None:
            keep &= np.isin(self.classes, np.asarray(classes))
        return self[keep]

    @staticmethod
    def concatenate(parts: Sequence[Detections]) -> Detections:
        if not parts:
            return Detections.empty()
        return Detections(
            np.concatenate([p.boxes_xyxy for p in parts]),
            np.concatenate([p.scores for p in parts]),
            np.concatenate([p.classes for p in parts]),
            parts[0].class_names,
        )
