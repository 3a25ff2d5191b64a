"""Torch dataset of a COCO file: (list of images [3,H,W] in [0,1], list of torchvision targets) batches.

Batches are built in ``__getitems__`` (images differ in size, so there is no stacking); keys come
from `datasets.samplers.EpochSampler` (``epoch * n + index``) and seed the augmentation, so a
resumed run sees the same flips.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.instseg.augment import augment
from datasets.instseg.coco import CocoInstances
from datasets.samplers import split_keys
from uavloc.errors import DataError


def read_rgb(path) -> np.ndarray:
    """RGB uint8 [H, W, 3] of an image file, or a one-line DataError."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"{path}: missing or not a readable image; fix: check data.image_root and the file")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


class InstanceSegDataset(Dataset):
    """Images ``indices`` of ``coco``; ``train`` switches augmentation on (flip) and drops crowd boxes."""

    def __init__(
        self,
        coco: CocoInstances,
        indices: Sequence[int],
        train: bool = False,
        flip_prob: float = 0.5,
        seed: int = 0,
    ):
        self.coco = coco
        self.indices = np.asarray(indices, dtype=np.int64)
        self.train = bool(train)
        self.flip_prob = float(flip_prob)
        self.seed = int(seed)

    def __len__(self) -> int:
        return len(self.indices)

    def load(self, key: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        epoch, i = split_keys(np.array([key]), len(self.indices))
        index = int(self.indices[int(i[0])])
        rec = self.coco.images[index]
        image = read_rgb(rec.path)
        if image.shape[:2] != (rec.height, rec.width):
            raise DataError(
                f"{rec.path}: image is {image.shape[1]}x{image.shape[0]} but the COCO file says "
                f"{rec.width}x{rec.height}; fix the file or the image"
            )
        targets = self.coco.targets(index)
        if self.train:
            crowd = targets["iscrowd"] == 1
            targets = {k: v[~crowd] for k, v in targets.items()}
            rng = np.random.default_rng([self.seed, int(epoch[0]), index])
            image, targets = augment(image, targets, rng, self.flip_prob)
        tensors = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in targets.items()}
        tensors["image_id"] = torch.tensor(rec.image_id, dtype=torch.int64)
        return torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).float().div_(255.0), tensors

    def __getitem__(self, key: int):
        return self.load(int(key))

    def __getitems__(self, keys: Sequence[int]):
        pairs = [self.load(int(k)) for k in keys]
        return [p[0] for p in pairs], [p[1] for p in pairs]
