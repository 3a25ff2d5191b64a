"""Detection augmentation in numpy/OpenCV: mosaic, random affine, HSV, flips, copy-paste of masked targets.

Every function takes and returns ``(image HxWx3 uint8, boxes [N,4] xyxy px, classes [N])`` and draws
from the ``numpy.random.Generator`` it is given (seeded per sample from (seed, epoch, index) by the
dataset, so a resumed run sees the same augmentations). Settings mirror Ultralytics' names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class AugmentConfig:
    """Probabilities and ranges of every augmentation (``data.augment.*`` in the config)."""

    mosaic: float = 1.0
    close_mosaic: int = 10  # epochs at the end trained without mosaic
    degrees: float = 0.0
    translate: float = 0.1
    scale: float = 0.5
    shear: float = 0.0
    hsv_h: float = 0.015
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    fliplr: float = 0.5
    flipud: float = 0.0
    copy_paste: float = 0.0  # probability per image of pasting targets from other images
    copy_paste_max: int = 3  # targets pasted per image at most
    copy_paste_scale: tuple[float, float] = (0.7, 1.4)
    min_box_px: float = 1.0  # boxes narrower/shorter than this after a transform are dropped
    min_area_ratio: float = 0.1  # ... or keeping less than this fraction of their area


def hsv_jitter(image: np.ndarray, rng: np.random.Generator, h: float, s: float, v: float) -> np.ndarray:
    """Random hue/saturation/value gains through one lookup table per channel (as Ultralytics)."""
    if not (h or s or v):
        return image
    gains = rng.uniform(-1, 1, 3) * np.array([h, s, v]) + 1
    hue, sat, val = cv2.split(cv2.cvtColor(image, cv2.COLOR_RGB2HSV))
    x = np.arange(256, dtype=np.float64)
    lut_h = ((x * gains[0]) % 180).astype(np.uint8)
    lut_s = np.clip(x * gains[1], 0, 255).astype(np.uint8)
    lut_v = np.clip(x * gains[2], 0, 255).astype(np.uint8)
    merged = cv2.merge((cv2.LUT(hue, lut_h), cv2.LUT(sat, lut_s), cv2.LUT(val, lut_v)))
    return cv2.cvtColor(merged, cv2.COLOR_HSV2RGB)


def flip(image: np.ndarray, boxes: np.ndarray, horizontal: bool) -> tuple[np.ndarray, np.ndarray]:
    h, w = image.shape[:2]
    b = boxes.copy()
    if horizontal:
        image = image[:, ::-1]
        b[:, [0, 2]] = w - boxes[:, [2, 0]]
    else:
        image = image[::-1]
        b[:, [1, 3]] = h - boxes[:, [3, 1]]
    return np.ascontiguousarray(image), b


def affine_matrix(
    rng: np.random.Generator, height: int, width: int, out_hw: tuple[int, int], cfg: AugmentConfig
) -> np.ndarray:
    """2x3 matrix: centre, rotate+scale, shear, translate into an ``out_hw`` canvas (Ultralytics' random_perspective)."""
    oh, ow = out_hw
    c = np.eye(3)
    c[0, 2], c[1, 2] = -width / 2, -height / 2
    r = np.eye(3)
    angle = rng.uniform(-cfg.degrees, cfg.degrees)
    s = rng.uniform(1 - cfg.scale, 1 + cfg.scale)
    r[:2] = cv2.getRotationMatrix2D((0, 0), angle, s)
    sh = np.eye(3)
    sh[0, 1] = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    sh[1, 0] = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    t = np.eye(3)
    t[0, 2] = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * ow
    t[1, 2] = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * oh
    return (t @ sh @ r @ c)[:2]


def transform_boxes(boxes: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Axis-aligned hull of the four transformed corners of every box."""
    if len(boxes) == 0:
        return boxes.reshape(0, 4).astype(np.float32)
    corners = boxes[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 2)
    moved = np.c_[corners, np.ones(len(corners))] @ matrix.T
    moved = moved.reshape(-1, 4, 2)
    return np.concatenate([moved.min(1), moved.max(1)], 1).astype(np.float32)


def filter_boxes(
    before: np.ndarray, after: np.ndarray, hw: tuple[int, int], gain: float, cfg: AugmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Clip to the canvas; keep boxes still >= ``min_box_px`` wide/tall and keeping enough of their area."""
    h, w = hw
    clipped = after.copy()
    clipped[:, [0, 2]] = clipped[:, [0, 2]].clip(0, w)
    clipped[:, [1, 3]] = clipped[:, [1, 3]].clip(0, h)
    bw, bh = clipped[:, 2] - clipped[:, 0], clipped[:, 3] - clipped[:, 1]
    area0 = (before[:, 2] - before[:, 0]) * (before[:, 3] - before[:, 1]) * gain**2
    keep = (bw >= cfg.min_box_px) & (bh >= cfg.min_box_px) & (bw * bh >= cfg.min_area_ratio * area0 - 1e-9)
    return clipped, keep


def random_affine(
    image: np.ndarray,
    boxes: np.ndarray,
    classes: np.ndarray,
    rng: np.random.Generator,
    cfg: AugmentConfig,
    out_hw: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Warp ``image`` into an ``out_hw`` canvas (grey 114) with a random affine; boxes follow."""
    matrix = affine_matrix(rng, image.shape[0], image.shape[1], out_hw, cfg)
    warped = cv2.warpAffine(
        image, matrix, (out_hw[1], out_hw[0]), flags=cv2.INTER_LINEAR, borderValue=(114, 114, 114)
    )
    moved = transform_boxes(boxes, matrix)
    gain = float(np.sqrt(abs(np.linalg.det(matrix[:, :2]))))
    moved, keep = filter_boxes(boxes, moved, out_hw, gain, cfg)
    return warped, moved[keep], classes[keep]


def mosaic4(
    samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]], size: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Four images (each long side ~``size``) around a random centre of a 2size x 2size canvas."""
    s = size
    canvas = np.full((2 * s, 2 * s, 3), 114, np.uint8)
    xc, yc = (int(v) for v in rng.uniform(s * 0.5, s * 1.5, 2))
    all_boxes, all_classes = [], []
    for i, (image, boxes, classes) in enumerate(samples):
        h, w = image.shape[:2]
        if i == 0:  # top left
            x1a, y1a, x2a, y2a = max(xc - w, 0), max(yc - h, 0), xc, yc
            x1b, y1b, x2b, y2b = w - (x2a - x1a), h - (y2a - y1a), w, h
        elif i == 1:  # top right
            x1a, y1a, x2a, y2a = xc, max(yc - h, 0), min(xc + w, 2 * s), yc
            x1b, y1b, x2b, y2b = 0, h - (y2a - y1a), min(w, x2a - x1a), h
        elif i == 2:  # bottom left
            x1a, y1a, x2a, y2a = max(xc - w, 0), yc, xc, min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = w - (x2a - x1a), 0, w, min(y2a - y1a, h)
        else:  # bottom right
            x1a, y1a, x2a, y2a = xc, yc, min(xc + w, 2 * s), min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = 0, 0, min(w, x2a - x1a), min(y2a - y1a, h)
        canvas[y1a:y2a, x1a:x2a] = image[y1b:y2b, x1b:x2b]
        offset = np.array([x1a - x1b, y1a - y1b] * 2, dtype=np.float32)
        all_boxes.append(boxes + offset)
        all_classes.append(classes)
    return canvas, np.concatenate(all_boxes).reshape(-1, 4), np.concatenate(all_classes)


def target_mask(patch: np.ndarray, inner: tuple[int, int, int, int], threshold: float = 18.0) -> np.ndarray:
    """Soft mask [h,w] float32 of the target inside ``patch`` (box ``inner`` = x0,y0,x1,y1 in the patch).

    Real labels carry no masks: the background is the median colour of the patch border, the target
    the pixels inside the box differing from it by more than ``threshold``; an empty result falls
    back to the ellipse inscribed in the box. Edges are feathered so the paste leaves no seam.
    """
    h, w = patch.shape[:2]
    x0, y0, x1, y1 = inner
    border = np.concatenate([patch[0], patch[-1], patch[:, 0], patch[:, -1]]).astype(np.float32)
    background = np.median(border, axis=0)
    diff = np.abs(patch.astype(np.float32) - background).max(2)
    mask = np.zeros((h, w), np.float32)
    inside = diff[y0:y1, x0:x1] > threshold
    if inside.sum() < 2:
        centre = (int(round((x0 + x1) / 2)), int(round((y0 + y1) / 2)))
        axes = (max(1, int(round((x1 - x0) / 2))), max(1, int(round((y1 - y0) / 2))))
        cv2.ellipse(mask, centre, axes, 0, 0, 360, 1.0, -1)
    else:
        mask[y0:y1, x0:x1] = inside
        mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    return cv2.GaussianBlur(mask, (3, 3), 0)


def copy_paste(
    image: np.ndarray,
    boxes: np.ndarray,
    classes: np.ndarray,
    donors: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    rng: np.random.Generator,
    cfg: AugmentConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paste masked targets cut from ``donors`` at random free places of ``image`` (papers/001's copy-paste).

    Each target is cut with a margin, rescaled by ``copy_paste_scale``, masked by :func:`target_mask`
    and alpha-blended where it overlaps no existing box; its label is appended.
    """
    h, w = image.shape[:2]
    out = image.copy()
    boxes = boxes.reshape(-1, 4).astype(np.float32)
    new_boxes, new_classes = [boxes], [classes]
    occupied = boxes.copy()
    pasted = 0
    for donor_image, donor_boxes, donor_classes in donors:
        for box, cls in zip(donor_boxes, donor_classes):
            if pasted >= cfg.copy_paste_max:
                break
            dh, dw = donor_image.shape[:2]
            bw, bh = box[2] - box[0], box[3] - box[1]
            if bw < 1 or bh < 1:
                continue
            margin = int(max(2, 0.5 * max(bw, bh)))
            x0, y0 = int(max(0, np.floor(box[0]) - margin)), int(max(0, np.floor(box[1]) - margin))
            x1, y1 = int(min(dw, np.ceil(box[2]) + margin)), int(min(dh, np.ceil(box[3]) + margin))
            patch = donor_image[y0:y1, x0:x1]
            if patch.shape[0] < 3 or patch.shape[1] < 3:
                continue
            inner = (int(box[0]) - x0, int(box[1]) - y0, int(np.ceil(box[2])) - x0, int(np.ceil(box[3])) - y0)
            mask = target_mask(patch, inner)
            s = rng.uniform(*cfg.copy_paste_scale)
            ph, pw = max(3, int(round(patch.shape[0] * s))), max(3, int(round(patch.shape[1] * s)))
            if ph >= h or pw >= w:
                continue
            patch = cv2.resize(patch, (pw, ph), interpolation=cv2.INTER_LINEAR)
            mask = cv2.resize(mask, (pw, ph), interpolation=cv2.INTER_LINEAR)[..., None]
            sx, sy = pw / (x1 - x0), ph / (y1 - y0)
            px, py = int(rng.integers(0, w - pw + 1)), int(rng.integers(0, h - ph + 1))
            target = np.array(
                [
                    px + (box[0] - x0) * sx,
                    py + (box[1] - y0) * sy,
                    px + (box[2] - x0) * sx,
                    py + (box[3] - y0) * sy,
                ],
                dtype=np.float32,
            )
            if len(occupied):
                lt = np.maximum(occupied[:, :2], [px, py])
                rb = np.minimum(occupied[:, 2:], [px + pw, py + ph])
                if np.any(np.all(rb > lt, axis=1)):
                    continue  # never cover a labelled target
            region = out[py : py + ph, px : px + pw].astype(np.float32)
            out[py : py + ph, px : px + pw] = (mask * patch + (1 - mask) * region).round().astype(np.uint8)
            new_boxes.append(target[None])
            new_classes.append(np.asarray([cls], np.int64))
            occupied = np.concatenate([occupied, np.array([[px, py, px + pw, py + ph]], np.float32)])
            pasted += 1
    return out, np.concatenate(new_boxes), np.concatenate(new_classes)
