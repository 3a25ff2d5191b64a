"""InstanceSegDataModule on the synthetic indoor set: split by room, batches torchvision trains on, flips."""

from __future__ import annotations

import numpy as np
import torch

from datasets.instseg.augment import hflip
from datasets.instseg.datamodule import InstanceSegDataModule
from datasets.synth.indoor import CLASSES


def test_split_by_room_and_batches(tiny_indoor_root):
    dm = InstanceSegDataModule(
        annotations=str(tiny_indoor_root / "annotations.json"), batch_size=2, num_workers=0
    )
    dm.setup()
    assert dm.class_names == CLASSES and dm.model_overrides() == {"net.class_names": CLASSES}
    rooms = {s: {dm.coco(s).images[i].group for i in dm._split[s]} for s in ("train", "val", "test")}
    assert all(rooms.values()) and not (rooms["train"] & rooms["val"] or rooms["train"] & rooms["test"])
    images, targets = next(iter(dm.train_dataloader()))
    assert len(images) == 2 and images[0].shape == (3, 120, 160) and images[0].dtype == torch.float32
    t = targets[0]
    assert t["masks"].shape[1:] == (120, 160) and len(t["boxes"]) == len(t["labels"]) == len(t["masks"])
    assert int(t["labels"].min()) >= 1 and int(t["labels"].max()) <= len(CLASSES)
    # boxes enclose their masks (after the random flip as well)
    for box, mask in zip(t["boxes"], t["masks"]):
        ys, xs = np.nonzero(mask.numpy())
        assert box[0] <= xs.min() + 0.5 and box[2] >= xs.max() + 0.5 and box[1] <= ys.min() + 0.5


def test_flip_is_consistent():
    image = np.zeros((10, 20, 3), np.uint8)
    masks = np.zeros((1, 10, 20), np.uint8)
    masks[0, 2:5, 3:8] = 1
    image[masks[0] == 1] = 255
    targets = {"boxes": np.array([[3.0, 2.0, 8.0, 5.0]], np.float32), "masks": masks}
    fi, ft = hflip(image, targets)
    ys, xs = np.nonzero(ft["masks"][0])
    np.testing.assert_allclose(ft["boxes"][0], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
    np.testing.assert_array_equal(fi[..., 0] == 255, ft["masks"][0] == 1)


def test_augmentation_is_seeded_by_epoch(tiny_indoor_root):
    dm = InstanceSegDataModule(annotations=str(tiny_indoor_root / "annotations.json"), num_workers=0, seed=3)
    ds = dm.dataset("train")
    a, _ = ds[0]
    b, _ = ds[0]
    assert torch.equal(a, b)
    flips = {bool(torch.equal(ds[k * len(ds)][0], a)) for k in range(8)}
    assert flips == {True, False}  # some epochs flip image 0, some do not
