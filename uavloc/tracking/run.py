"""Run a tracker over a whole sequence of per-frame detections (and optional frames for BoT-SORT's GMC)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from uavloc.tracking.botsort import BotSortTracker
from uavloc.tracking.bytetrack import ByteTracker
from uavloc.tracking.config import BotSortConfig, ByteTrackConfig, load_tracker_config
from uavloc.tracking.motfile import MotRows

__all__ = ["make_tracker", "track_sequence"]


def make_tracker(config: ByteTrackConfig | str | dict | None = "bytetrack", encoder=None) -> ByteTracker:
    """A tracker from a config object, a name ('bytetrack' / 'botsort'), a YAML path or a dict.

    BoT-SORT with ``with_reid: true`` and no ``encoder`` gets the colour-histogram encoder
    (:class:`uavloc.tracking.appearance.HistogramEncoder`); pass an ONNX ReID callable to replace it.
    """
    cfg = config if isinstance(config, ByteTrackConfig) else load_tracker_config(config)
    if isinstance(cfg, BotSortConfig):
        if cfg.with_reid and encoder is None:
            from uavloc.tracking.appearance import HistogramEncoder

            encoder = HistogramEncoder()
        return BotSortTracker(cfg, encoder=encoder)
    return ByteTracker(cfg)


def track_sequence(
    tracker: ByteTracker,
    detections: MotRows,
    frames: Iterable[int] | None = None,
    images: Iterator[np.ndarray] | None = None,
) -> MotRows:
    """Feed every frame number (default: first..last detection frame) in order; returns track rows.

    ``images`` yields the frame images in the same order (used by BoT-SORT camera-motion
    compensation and appearance); frames without detections still advance the tracker.
    """
    if frames is None:
        frames = (
            range(int(detections.frame.min()), int(detections.frame.max()) + 1) if len(detections) else []
        )
    out_f, out_i, out_b, out_s, out_c = [], [], [], [], []
    for f in frames:
        image = next(images, None) if images is not None else None
        b, s, c = detections.at(f)
        res = tracker.update(b, s, c, image=image)
        if len(res):
            out_f.append(np.full(len(res), f))
            out_i.append(res.ids)
            out_b.append(res.boxes)
            out_s.append(res.scores)
            out_c.append(res.classes)
    if not out_f:
        return MotRows(
            np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0), np.zeros(0, int)
        )
    return MotRows(
        np.concatenate(out_f).astype(np.int64), np.concatenate(out_i), np.concatenate(out_b),
        np.concatenate(out_s), np.concatenate(out_c),
    )  # fmt: skip
