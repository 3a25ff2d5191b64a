"""Reuse a segment's SegMap descriptor across frames while its view has barely changed.

At 30 Hz consecutive frames see the same objects from almost the same pose, and the SegMap CNN
(2.5-5 ms per segment on one core) costs more than everything else in the extraction stage. A
segment of the current frame takes the descriptor of a recent segment when both carry the same
label, their image boxes overlap (IoU >= ``min_box_iou``), their point counts are within
``max_count_ratio`` of each other and that descriptor was computed at most ``max_age_s`` ago;
every other segment is described afresh. The age bound refreshes a growing or turning view, and
the assignment is one-to-one, so two segments never share one descriptor.

Frames must come in time order (one front-end thread); an earlier time starts over.

Off by default: it halves the CNN calls on the rendered room and moves descriptor retrieval by
at most 3 points (``benchmarks/descriptor_reuse_retrieval.py``), but the real-time runs there track
worse with it (median 0.258 against 0.173 m), for a reason not yet found (docs/navigation.md,
"The descriptor's frame").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavloc.errors import ConfigError

from .maps import FrameSegments

__all__ = ["DescriptorReuseConfig", "ReusingDescriber", "segment_boxes", "box_iou"]


@dataclass(frozen=True)
class DescriptorReuseConfig:
    """When a segment may take a recent segment's descriptor (``enabled`` False: never)."""

    enabled: bool = False
    min_box_iou: float = 0.7
    max_count_ratio: float = 1.25
    max_age_s: float = 0.2

    def __post_init__(self) -> None:
        if not 0.0 < self.min_box_iou <= 1.0:
            raise ConfigError(f"descriptor_reuse.min_box_iou={self.min_box_iou}: a fraction in (0, 1]")
        if not self.max_count_ratio >= 1.0:
            raise ConfigError(f"descriptor_reuse.max_count_ratio={self.max_count_ratio}: must be >= 1")
        if not self.max_age_s >= 0.0:
            raise ConfigError(f"descriptor_reuse.max_age_s={self.max_age_s}: must be >= 0 s")


def segment_boxes(frame: FrameSegments, K: np.ndarray) -> np.ndarray:
    """Image box [S, 4] (u0, v0, u1, v1 px) of each segment's camera-frame points, projected with ``K``."""
    if len(frame) == 0:
        return np.zeros((0, 4))
    p = frame.points
    z = np.maximum(p[:, 2], 1e-6)
    uv = np.stack([K[0, 0] * p[:, 0] / z + K[0, 2], K[1, 1] * p[:, 1] / z + K[1, 2]], axis=1)
    starts = frame.offsets[:-1]
    return np.concatenate([np.minimum.reduceat(uv, starts), np.maximum.reduceat(uv, starts)], axis=1)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU [A, B] of boxes (x0, y0, x1, y1)."""
    lo = np.maximum(a[:, None, :2], b[None, :, :2])
    hi = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = inter / (area_a[:, None] + area_b[None] - inter)
    return np.nan_to_num(iou, nan=0.0)


@dataclass
class _Described:
    t: float
    born: np.ndarray  # [P] time each descriptor was computed
    boxes: np.ndarray
    labels: np.ndarray
    counts: np.ndarray
    descriptors: np.ndarray


class ReusingDescriber:
    """``ReusingDescriber(describe, K, config)(frame)`` -> descriptors [S, D] of ``frame``'s segments.

    ``describe`` maps a list of [n, 3] point arrays to descriptors (``SegmentDescriber.describe``);
    ``R`` rotates the points it is given (``maps.descriptor_rotation``; the boxes stay in the camera).
    ``computed`` and ``reused`` count segments since construction.
    """

    def __init__(self, describe: Callable[[list[np.ndarray]], np.ndarray], K: np.ndarray,
                 config: DescriptorReuseConfig | None = None):  # fmt: skip
        self.describe = describe
        self.K = np.asarray(K, dtype=np.float64)
        self.config = DescriptorReuseConfig() if config is None else config
        self._last: _Described | None = None
        self.computed = 0
        self.reused = 0

    def reset(self) -> None:
        self._last = None

    def _sources(self, frame: FrameSegments, boxes: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """Row of the last frame whose descriptor each segment takes (-1: describe afresh)."""
        src = np.full(len(frame), -1, dtype=np.int64)
        last, cfg = self._last, self.config
        if last is None or len(last.labels) == 0 or len(frame) == 0:
            return src
        ratio = counts[:, None] / last.counts[None, :].astype(np.float64)
        ok = (
            (frame.labels[:, None] == last.labels[None, :])
            & (ratio <= cfg.max_count_ratio)
            & (ratio >= 1.0 / cfg.max_count_ratio)
            & ((frame.t - last.born)[None, :] <= cfg.max_age_s)
        )
        iou = np.where(ok, box_iou(boxes, last.boxes), 0.0)
        rows, cols = linear_sum_assignment(-iou)  # one-to-one, largest total overlap
        take = iou[rows, cols] >= cfg.min_box_iou
        src[rows[take]] = cols[take]
        return src

    def __call__(self, frame: FrameSegments, R: np.ndarray | None = None) -> np.ndarray:
        if not self.config.enabled:  # the default: no boxes, no state, every segment described
            self.computed += len(frame)
            return np.asarray(self.describe(frame.segments(R)), dtype=np.float32)
        if self._last is not None and frame.t < self._last.t:
            self.reset()  # a new replay or sequence
        boxes = segment_boxes(frame, self.K)
        counts = np.diff(frame.offsets)
        src = self._sources(frame, boxes, counts)
        fresh = np.flatnonzero(src < 0)
        born = np.full(len(frame), float(frame.t))
        new = None
        if len(fresh) or self._last is None:  # an empty first frame still learns the descriptor size
            segments = frame.segments(R)
            new = np.asarray(self.describe([segments[s] for s in fresh]), dtype=np.float32)
        dim = new.shape[-1] if new is not None else self._last.descriptors.shape[1]
        descriptors = np.zeros((len(frame), dim), dtype=np.float32)
        if len(fresh):
            descriptors[fresh] = new
        kept = np.flatnonzero(src >= 0)
        if len(kept):
            descriptors[kept] = self._last.descriptors[src[kept]]
            born[kept] = self._last.born[src[kept]]
        self.computed += len(fresh)
        self.reused += len(kept)
        self._last = _Described(float(frame.t), born, boxes, frame.labels.copy(), counts, descriptors)
        return descriptors
