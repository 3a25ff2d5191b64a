"""In-memory index of a detection set: one record per image (path, size, boxes, classes, group)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from uavloc.errors import DataError


@dataclass
class DetRecord:
    """One image: ``boxes`` float32 [N,4] xyxy pixels (continuous convention), ``classes`` int64 [N]."""

    image: Path
    width: int
    height: int
    boxes: np.ndarray
    classes: np.ndarray
    group: str = ""  # what must not straddle splits (clip, sequence)
    image_id: int = 0

    def __post_init__(self) -> None:
        self.boxes = np.asarray(self.boxes, dtype=np.float32).reshape(-1, 4)
        self.classes = np.asarray(self.classes, dtype=np.int64).reshape(-1)
        if len(self.boxes) != len(self.classes):
            raise DataError(f"{self.image}: {len(self.boxes)} boxes but {len(self.classes)} classes")


@dataclass
class DetSet:
    """Records plus the class names they index; ``splits`` maps split name -> record indices when the set fixes them."""

    records: list[DetRecord]
    class_names: list[str]
    splits: dict[str, np.ndarray] = field(default_factory=dict)
    root: Path | None = None

    def __len__(self) -> int:
        return len(self.records)

    def groups(self) -> np.ndarray:
        return np.asarray([r.group for r in self.records])

    def subset(self, indices: Sequence[int]) -> DetSet:
        return DetSet([self.records[i] for i in indices], self.class_names, {}, self.root)

    def check_classes(self) -> None:
        n = len(self.class_names)
        for r in self.records:
            if len(r.classes) and (r.classes.min() < 0 or r.classes.max() >= n):
                raise DataError(
                    f"{r.image}: class index {int(r.classes.max())} outside the {n} names {self.class_names}; "
                    "fix the label file or the names in data.yaml"
                )


def read_image_rgb(path: str | Path) -> np.ndarray:
    """RGB uint8 HxWx3 from disk; a missing or corrupt file is a one-line DataError."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"{path}: missing or not a readable image; check the file or remove its label")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file (reads only the header where PIL can)."""
    try:
        from PIL import Image

        with Image.open(path) as im:
            return int(im.width), int(im.height)
    except Exception as exc:
        raise DataError(f"{path}: missing or not a readable image ({type(exc).__name__})") from None
