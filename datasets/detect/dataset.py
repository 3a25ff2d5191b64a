"""Torch dataset of detection records: augmented square crops for training, letterboxed frames for eval.

Keys come from ``datasets.samplers.EpochSampler`` (``epoch * n + index``), so each sample's
augmentation is seeded by (seed, epoch, index) and mosaic switches off for the last
``close_mosaic`` epochs inside the workers without reloading anything.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.detect.augment import AugmentConfig, copy_paste, flip, hsv_jitter, mosaic4, random_affine
from datasets.detect.records import DetRecord, read_image_rgb
from uavloc.detect.preprocess import letterbox


class DetectionDataset(Dataset):
    """``records`` -> dicts of image (uint8 CHW), targets (cls, xyxy input px), gt (original px), letterbox."""

    def __init__(
        self,
        records: Sequence[DetRecord],
        image_size: int,
        train: bool,
        augment: AugmentConfig | None = None,
        seed: int = 0,
        max_epochs: int | None = None,
        stride: int = 32,
    ):
        self.records = list(records)
        self.image_size = int(image_size)
        self.train = bool(train)
        self.augment = augment if train else None
        self.seed = int(seed)
        self.max_epochs = max_epochs
        self.stride = int(stride)

    def __len__(self) -> int:
        return len(self.records)

    def mosaic_enabled(self, epoch: int) -> bool:
        cfg = self.augment
        if cfg is None or cfg.mosaic <= 0:
            return False
        return self.max_epochs is None or epoch < self.max_epochs - cfg.close_mosaic

    def load_resized(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Image scaled so its long side is ``image_size`` (keeps aspect), with its boxes."""
        r = self.records[index]
        image = read_image_rgb(r.image)
        h, w = image.shape[:2]
        gain = self.image_size / max(h, w)
        boxes = r.boxes.copy()
        if (h, w) != (r.height, r.width):  # the label file's size disagrees with the pixels: rescale
            boxes *= np.array([w / r.width, h / r.height] * 2, dtype=np.float32)
        if gain != 1:
            image = cv2.resize(
                image,
                (round(w * gain), round(h * gain)),
                interpolation=cv2.INTER_LINEAR if gain > 1 else cv2.INTER_AREA,
            )
            boxes = boxes * np.float32(gain)
        return image, boxes, r.classes.copy()

    def _train_sample(self, index: int, epoch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cfg = self.augment or AugmentConfig(
            mosaic=0, translate=0, scale=0, hsv_h=0, hsv_s=0, hsv_v=0, fliplr=0
        )
        rng = np.random.default_rng([self.seed, epoch, index])
        s = self.image_size
        n = len(self.records)
        if self.mosaic_enabled(epoch) and rng.random() < cfg.mosaic:
            others = rng.integers(0, n, 3)
            image, boxes, classes = mosaic4([self.load_resized(i) for i in [index, *others]], s, rng)
        else:
            image, boxes, classes = self.load_resized(index)
        if cfg.copy_paste > 0 and rng.random() < cfg.copy_paste:
            donors = [self.load_resized(int(i)) for i in rng.integers(0, n, 2)]
            image, boxes, classes = copy_paste(image, boxes, classes, donors, rng, cfg)
        image, boxes, classes = random_affine(image, boxes, classes, rng, cfg, (s, s))
        image = hsv_jitter(image, rng, cfg.hsv_h, cfg.hsv_s, cfg.hsv_v)
        if rng.random() < cfg.fliplr:
            image, boxes = flip(image, boxes, horizontal=True)
        if rng.random() < cfg.flipud:
            image, boxes = flip(image, boxes, horizontal=False)
        return image, boxes, classes

    def __getitem__(self, key: int) -> dict[str, Any]:
        epoch, index = divmod(int(key), len(self.records))
        r = self.records[index]
        if self.train:
            image, boxes, classes = self._train_sample(index, epoch)
            scale, pad = 1.0, (0.0, 0.0)
        else:
            raw = read_image_rgb(r.image)
            image, lb = letterbox(raw, self.image_size, self.stride)
            boxes = r.boxes * np.float32(lb.scale) + np.array([lb.pad_x, lb.pad_y] * 2, np.float32)
            classes = r.classes
            scale, pad = lb.scale, (lb.pad_x, lb.pad_y)
        targets = np.concatenate([classes[:, None].astype(np.float32), boxes.reshape(-1, 4)], 1)
        gt = np.concatenate([r.classes[:, None].astype(np.float32), r.boxes], 1)
        return {
            "image": torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))),
            "targets": torch.from_numpy(targets.astype(np.float32)),
            "gt": torch.from_numpy(gt.astype(np.float32)),
            "image_id": int(r.image_id),
            "scale": float(scale),
            "pad": pad,
            "orig_hw": (int(r.height), int(r.width)),
        }


def collate_detections(samples: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack images; targets/gt become [N,6] (image index, class, x1, y1, x2, y2)."""

    def with_index(key: str) -> torch.Tensor:
        parts = [
            torch.cat([torch.full((len(s[key]), 1), float(i)), s[key]], 1) for i, s in enumerate(samples)
        ]
        return torch.cat(parts) if parts else torch.zeros(0, 6)

    return {
        "images": torch.stack([s["image"] for s in samples]),
        "targets": with_index("targets"),
        "gt": with_index("gt"),
        "image_id": torch.tensor([s["image_id"] for s in samples], dtype=torch.long),
        "scale": torch.tensor([s["scale"] for s in samples], dtype=torch.float32),
        "pad": torch.tensor([s["pad"] for s in samples], dtype=torch.float32),
        "orig_hw": torch.tensor([s["orig_hw"] for s in samples], dtype=torch.long),
    }
