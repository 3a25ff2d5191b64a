"""Halmstad drone-detection clips (``labels/<clip>_LABELS.csv``: ``frame,label,x,y,width,height``, 0-based
frames, top-left pixels) and a seeded detector model that degrades the ground truth realistically.

The degradation stands in for a detector until an ONNX one runs on the videos: per-frame centre and
size jitter proportional to the box size (plus a pixel floor), bursty misses (a two-state Markov
chain), Poisson false positives of target-like size, a score per box drawn around a per-clip level,
occasional low-score frames (the case ByteTrack's second association exists for), and occasional
splits of one target into two lower-score boxes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.tracking.motfile import MotRows

__all__ = ["HALMSTAD_CLASSES", "read_halmstad_labels", "single_target_clips", "DetectionNoise", "degrade"]

HALMSTAD_CLASSES = ("AIRPLANE", "BIRD", "DRONE", "HELICOPTER")


def read_halmstad_labels(path: str | Path) -> MotRows:
    """Ground truth of one clip as MOT rows (0-based frames kept, id 1 per row order within a frame)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such Halmstad label file (expected labels/<clip>_LABELS.csv)")
    lines = path.read_text().strip().splitlines()
    if not lines or not lines[0].startswith("frame,label,x,y,width,height"):
        raise DataError(f"{path}: header must be 'frame,label,x,y,width,height'")
    rows = [ln.split(",") for ln in lines[1:] if ln.strip()]
    try:
        frame = np.array([int(r[0]) for r in rows], dtype=np.int64)
        xywh = np.array([[float(v) for v in r[2:6]] for r in rows]).reshape(-1, 4)
        cls = np.array([HALMSTAD_CLASSES.index(r[1]) for r in rows], dtype=int)
    except (ValueError, IndexError) as exc:
        raise DataError(f"{path}: malformed row ({exc}); expected frame,label,x,y,width,height") from None
    order = np.argsort(frame, kind="stable")
    frame, xywh, cls = frame[order], xywh[order], cls[order]
    # id = 1 + index of the row within its frame (single-target clips: always 1)
    first = np.searchsorted(frame, frame, "left")
    ids = 1 + np.arange(len(frame)) - first
    boxes = np.column_stack([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]])
    return MotRows(frame, ids, boxes, np.ones(len(frame)), cls)


def single_target_clips(root: str | Path) -> list[str]:
    """Clip names whose label file never has two boxes in one frame (the paper's test case)."""
    labels = Path(root) / "labels"
    if not labels.is_dir():
        raise DataError(f"{labels}: no such folder; pass the halmstad data root (../shared/data/halmstad)")
    out = []
    for p in sorted(labels.glob("*_LABELS.csv")):
        gt = read_halmstad_labels(p)
        if len(gt) and len(np.unique(gt.frame)) == len(gt):
            out.append(p.name[: -len("_LABELS.csv")])
    return out


@dataclass(frozen=True)
class DetectionNoise:
    """Parameters of :func:`degrade` (all rates per frame)."""

    centre_sigma_rel: float = 0.08  # centre jitter, fraction of the box size
    size_sigma_rel: float = 0.08  # log-size jitter
    sigma_floor_px: float = 0.5
    miss_start: float = 0.05  # P(a miss burst starts)
    miss_continue: float = 0.6  # P(a miss burst goes on to the next frame)
    fp_rate: float = 0.05  # mean false positives per frame
    score_mean: float = 0.7
    score_sigma: float = 0.12
    low_score_rate: float = 0.08  # frames where the true box scores in the low band (0.1-0.25)
    split_rate: float = 0.02  # frames where the target splits into two low-score halves


def degrade(
    gt: MotRows, image_size: tuple[int, int], noise: DetectionNoise | None = None, seed: int = 0
) -> MotRows:
    """Detector-like MOT rows (id -1) from ground truth; deterministic for a seed. ``image_size = (W, H)``."""
    nz = noise or DetectionNoise()
    rng = np.random.default_rng(seed)
    W, H = image_size
    n = len(gt)
    size = gt.boxes[:, 2:] - gt.boxes[:, :2]
    centre = (gt.boxes[:, :2] + gt.boxes[:, 2:]) / 2
    sig = np.maximum(size * nz.centre_sigma_rel, nz.sigma_floor_px)
    centre = centre + rng.normal(size=(n, 2)) * sig
    size = np.maximum(size * np.exp(rng.normal(size=(n, 2)) * nz.size_sigma_rel), 1.0)
    # bursty misses: a two-state chain over the clip's frames
    frames = np.unique(gt.frame)
    u = rng.random(len(frames))
    missing = np.zeros(len(frames), bool)
    state = False
    for i in range(len(frames)):  # sequential by nature (Markov chain), over frames not pixels
        state = u[i] < (nz.miss_continue if state else nz.miss_start)
        missing[i] = state
    keep = ~np.isin(gt.frame, frames[missing])
    scores = np.clip(rng.normal(nz.score_mean, nz.score_sigma, n), 0.26, 0.99)
    low = rng.random(n) < nz.low_score_rate
    scores[low] = rng.uniform(0.11, 0.24, low.sum())
    boxes = np.column_stack([centre - size / 2, centre + size / 2])
    out_f, out_b, out_s, out_c = [gt.frame[keep]], [boxes[keep]], [scores[keep]], [gt.classes[keep]]
    # splits: the kept box becomes two halves along its longer side with low-ish scores
    split = keep & (rng.random(n) < nz.split_rate)
    if split.any():
        b = boxes[split]
        wide = (b[:, 2] - b[:, 0]) >= (b[:, 3] - b[:, 1])
        mid_x, mid_y = (b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2
        left = np.where(
            wide[:, None],
            np.column_stack([b[:, 0], b[:, 1], mid_x, b[:, 3]]),
            np.column_stack([b[:, 0], b[:, 1], b[:, 2], mid_y]),
        )
        right = np.where(
            wide[:, None],
            np.column_stack([mid_x, b[:, 1], b[:, 2], b[:, 3]]),
            np.column_stack([b[:, 0], mid_y, b[:, 2], b[:, 3]]),
        )
        idx = np.flatnonzero(keep)
        pos = np.searchsorted(idx, np.flatnonzero(split))
        out_b[0][pos] = left
        out_s[0][pos] = rng.uniform(0.15, 0.4, len(pos))
        out_f.append(gt.frame[split])
        out_b.append(right)
        out_s.append(rng.uniform(0.15, 0.4, len(pos)))
        out_c.append(gt.classes[split])
    # false positives: Poisson per frame, target-like sizes, uniform positions, low-mid scores
    all_frames = np.arange(frames.min(), frames.max() + 1) if len(frames) else np.zeros(0, int)
    k = rng.poisson(nz.fp_rate, len(all_frames))
    m = int(k.sum())
    if m:
        med = np.median(gt.boxes[:, 2:] - gt.boxes[:, :2], axis=0) if n else np.array([10.0, 10.0])
        wh = med * np.exp(rng.normal(0, 0.3, (m, 2)))
        xy = rng.uniform([0, 0], [W, H], (m, 2))
        out_f.append(np.repeat(all_frames, k))
        out_b.append(np.column_stack([xy - wh / 2, xy + wh / 2]))
        out_s.append(rng.uniform(0.1, 0.5, m))
        out_c.append(rng.integers(0, len(HALMSTAD_CLASSES), m))
    f = np.concatenate(out_f)
    b = np.concatenate(out_b)
    b[:, [0, 2]] = np.clip(b[:, [0, 2]], 0, W)
    b[:, [1, 3]] = np.clip(b[:, [1, 3]], 0, H)
    order = np.argsort(f, kind="stable")
    return MotRows(
        f[order],
        -np.ones(len(f), np.int64),
        b[order],
        np.concatenate(out_s)[order],
        np.concatenate(out_c)[order].astype(int),
    )
