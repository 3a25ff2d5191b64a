"""Augmentation geometry against OpenCV and pixel content; dataset determinism and close_mosaic."""

from __future__ import annotations

import cv2
import numpy as np

from datasets.detect.augment import (
    AugmentConfig,
    copy_paste,
    flip,
    hsv_jitter,
    mosaic4,
    random_affine,
    target_mask,
    transform_boxes,
)
from datasets.detect.dataset import DetectionDataset, collate_detections
from datasets.detect.records import DetRecord


def _scene(h=64, w=80, box=(20, 10, 30, 18), value=255):
    image = np.full((h, w, 3), 60, np.uint8)
    x1, y1, x2, y2 = box
    image[y1:y2, x1:x2] = value
    return image, np.array([box], np.float32), np.array([1])


def test_transform_boxes_matches_cv2_transform_of_corners():
    rng = np.random.default_rng(0)
    matrix = cv2.getRotationMatrix2D((30, 20), 17.0, 1.3)
    boxes = np.array([[5, 6, 20, 30], [40, 10, 41, 12]], np.float32)
    corners = boxes[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 1, 2)
    moved = cv2.transform(corners, matrix).reshape(-1, 4, 2)
    want = np.concatenate([moved.min(1), moved.max(1)], 1)
    assert np.allclose(transform_boxes(boxes, matrix), want, atol=1e-4)
    del rng


def test_affine_moves_the_box_with_the_pixels():
    image, boxes, classes = _scene()
    cfg = AugmentConfig(degrees=0, translate=0.2, scale=0.4, shear=0)
    out, moved, cls = random_affine(image, boxes, classes, np.random.default_rng(3), cfg, (96, 96))
    assert out.shape == (96, 96, 3) and len(moved) == 1 and cls.tolist() == [1]
    x1, y1, x2, y2 = moved[0]
    bright = np.argwhere(out[..., 0] > 200)
    assert bright[:, 1].min() >= np.floor(x1) - 1 and bright[:, 1].max() <= np.ceil(x2) + 1
    assert bright[:, 0].min() >= np.floor(y1) - 1 and bright[:, 0].max() <= np.ceil(y2) + 1


def test_flip_twice_is_identity_and_flipped_box_covers_the_pixels():
    image, boxes, _ = _scene()
    f, fb = flip(image, boxes, horizontal=True)
    assert np.all(f[10:18, 80 - 30 : 80 - 20] == 255) and fb.tolist() == [[50, 10, 60, 18]]
    back, bb = flip(f, fb, horizontal=True)
    assert np.array_equal(back, image) and np.allclose(bb, boxes)


def test_hsv_with_zero_gains_is_identity():
    image, _, _ = _scene()
    assert np.array_equal(hsv_jitter(image, np.random.default_rng(0), 0, 0, 0), image)


def test_mosaic_boxes_point_at_their_images():
    rng = np.random.default_rng(5)
    samples = []
    for v in (100, 150, 200, 250):
        img = np.full((40, 40, 3), 10, np.uint8)
        img[10:20, 12:22] = v
        samples.append((img, np.array([[12, 10, 22, 20]], np.float32), np.array([0])))
    canvas, boxes, classes = mosaic4(samples, 40, rng)
    assert canvas.shape == (80, 80, 3) and len(boxes) == 4
    for (x1, y1, x2, y2), v in zip(boxes.astype(int), (100, 150, 200, 250)):
        patch = canvas[max(y1, 0) : y2, max(x1, 0) : x2, 0]
        if patch.size:  # a box cut off by the canvas edge may be empty here
            assert np.all(patch == v)


def test_copy_paste_adds_labelled_targets_without_covering_existing_ones():
    rng = np.random.default_rng(1)
    image, boxes, classes = _scene(box=(5, 5, 12, 12), value=250)
    donor, donor_boxes, donor_classes = _scene(box=(30, 30, 38, 36), value=0)
    cfg = AugmentConfig(copy_paste_max=2, copy_paste_scale=(1.0, 1.0))
    out, nb, nc = copy_paste(image, boxes, classes, [(donor, donor_boxes, np.array([3]))], rng, cfg)
    assert len(nb) == 2 and nc.tolist() == [1, 3]
    assert np.array_equal(out[5:12, 5:12], image[5:12, 5:12])  # the original target untouched
    x1, y1, x2, y2 = nb[1].round().astype(int)
    assert (x2 - x1, y2 - y1) == (8, 6) and out[y1:y2, x1:x2].mean() < 20  # the dark donor target
    del donor_classes
    mask = target_mask(donor[24:42, 24:44], (6, 6, 14, 12))
    assert mask[9, 10] > 0.9 and mask[0, 0] < 0.05


def _records(tmp_path, n=6):
    records = []
    for i in range(n):
        image, boxes, classes = _scene(h=48, w=64, box=(10 + i, 8, 20 + i, 16))
        path = tmp_path / f"{i}.png"
        cv2.imwrite(str(path), image)
        records.append(DetRecord(path, 64, 48, boxes, classes, f"g{i}", image_id=i + 1))
    return records


def test_dataset_is_deterministic_per_key_and_closes_mosaic(tmp_path):
    records = _records(tmp_path)
    cfg = AugmentConfig(mosaic=1.0, close_mosaic=2, copy_paste=0.5)
    ds = DetectionDataset(records, 64, train=True, augment=cfg, seed=0, max_epochs=5)
    a, b = ds[7], ds[7]
    assert np.array_equal(a["image"].numpy(), b["image"].numpy()) and np.array_equal(
        a["targets"], b["targets"]
    )
    assert a["image"].shape == (3, 64, 64)
    assert ds.mosaic_enabled(2) and not ds.mosaic_enabled(3) and not ds.mosaic_enabled(4)
    ev = DetectionDataset(records, 64, train=False)
    s = ev[0]
    # Letterbox: 64x48 -> 64x64 with 8 px bars; targets moved by the pad, gt kept in original pixels.
    assert s["pad"] == (0.0, 8.0) and np.allclose(s["targets"][0, 1:], [10, 16, 20, 24])
    assert np.allclose(s["gt"][0, 1:], [10, 8, 20, 16])
    batch = collate_detections([ev[0], ev[1]])
    assert batch["images"].shape == (2, 3, 64, 64) and batch["targets"][:, 0].tolist() == [0.0, 1.0]
