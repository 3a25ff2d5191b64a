"""The visual front end of ``uavloc navigate --frames``: RGB-D frames -> instance masks -> segments from
masks + depth (``uavloc.segments.extraction``) -> :class:`FrameSegments` in the camera frame.

RGB-D sequences use the project's layout (``uavloc.instseg.rgbd_io``): ``rgb/<name>.png``,
``depth/<name>.png`` (uint16, metres = value / ``depth_scale``), ``intrinsics.json`` and
``poses.csv`` (``timestamp_s,name,x,y,z,qw,qx,qy,qz`` = ``T_wc``; the poses are only needed for
mapping runs and for scoring). Masks come from the exported Mask R-CNN-lite
(``uavloc.instseg.segmenter.InstanceSegmenter``) or from any callable returning
``(masks [K,H,W] bool, labels [K] 0-based, scores [K])``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.errors import ConfigError, DataError
from uavloc.geometry import PinholeCamera

from .descriptor_reuse import DescriptorReuseConfig, ReusingDescriber
from .maps import FrameSegments

__all__ = ["RgbdFrame", "read_rgbd_sequence", "SegmentFrontEnd", "frame_from_extracted"]

MaskSource = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class RgbdFrame:
    t: float
    name: str
    rgb_path: Path
    depth_path: Path
    T_wc: np.ndarray | None


def frame_from_extracted(segments: list, t: float, T_wc: np.ndarray | None = None) -> FrameSegments:
    """Extraction ``Segment`` objects computed with ``T_wc = I`` (camera frame) -> :class:`FrameSegments`."""
    ids = [int(s.extra.get("instance_id", -1)) for s in segments]
    return FrameSegments.from_list(
        t, [s.points_world for s in segments], [s.label for s in segments], [s.centre_px for s in segments],
        instance_ids=np.asarray(ids, dtype=np.int64), T_wc=T_wc,
    )  # fmt: skip


def read_rgbd_sequence(folder: str | os.PathLike) -> tuple[list[RgbdFrame], PinholeCamera, float]:
    """``(frames, camera, depth_scale)`` of an RGB-D sequence folder (poses.csv optional)."""
    from uavloc.instseg.rgbd_io import read_intrinsics, read_poses

    folder = Path(folder)
    intr = read_intrinsics(folder / "intrinsics.json")
    poses = folder / "poses.csv"
    if poses.is_file():
        times, names, T_wc = read_poses(poses)
        frames = [RgbdFrame(float(t), n, folder / "rgb" / f"{n}.png", folder / "depth" / f"{n}.png", T)
                  for t, n, T in zip(times, names, T_wc)]  # fmt: skip
    else:
        raise DataError(
            f"{folder}: no poses.csv; frame times come from its timestamp_s column (poses may be 0)"
        )
    missing = [f.rgb_path for f in frames if not f.rgb_path.is_file()] + [
        f.depth_path for f in frames if not f.depth_path.is_file()
    ]
    if missing:
        raise DataError(
            f"{missing[0]}: listed in poses.csv but missing ({len(missing)} files); fix the sequence"
        )
    return frames, intr.camera, intr.depth_scale


class SegmentFrontEnd:
    """masks (segmenter) + depth -> camera-frame segments of one frame."""

    def __init__(self, masks: MaskSource, camera: PinholeCamera, extraction: dict | None = None,
                 class_names: Sequence[str] | None = None):  # fmt: skip
        from uavloc.segments.extraction import ExtractionConfig

        self.masks = masks
        self.camera = camera
        self.config = ExtractionConfig.from_dict(extraction)
        self.class_names = list(class_names) if class_names else None

    @classmethod
    def from_onnx(cls, model_path: str | os.PathLike, camera: PinholeCamera, extraction: dict | None = None,
                  score_threshold: float = 0.5, intra_op_threads: int | None = None,
                  spin: bool = True) -> SegmentFrontEnd:  # fmt: skip
        """With the exported Mask R-CNN-lite (refuses another family's ONNX). ``spin=False``: its
        idle onnxruntime threads sleep instead of busy-waiting (threads sharing cores with it)."""
        from uavloc.instseg.segmenter import InstanceSegmenter

        seg = InstanceSegmenter(
            model_path, score_threshold=score_threshold, intra_op_threads=intra_op_threads, spin=spin
        )

        def run(rgb: np.ndarray):
            det = seg(rgb)
            return det.masks, det.labels, det.scores

        return cls(run, camera, extraction, seg.class_names)

    def __call__(
        self, rgb: np.ndarray, depth_m: np.ndarray, t: float, T_wc: np.ndarray | None = None
    ) -> FrameSegments:
        return self.segments_from_masks(self.masks(rgb), rgb, depth_m, t, T_wc)

    def stages(self, describe: Callable[[list[np.ndarray]], np.ndarray] | None = None,
               reuse: DescriptorReuseConfig | None = None,
               rotation: Callable[[], np.ndarray | None] | None = None,
               skip_labels: Sequence[int] = (), segment_every: int = 1,
               reused_mask_erode_px: int = 0) -> list[Callable]:  # fmt: skip
        """The front end as two pipeline stages for ``realtime.run_realtime``: a ``CapturedFrame`` ->
        its masks (the segmenter), then masks + depth -> ``FrameSegments`` with descriptors
        (``reuse``: recent frames' descriptors kept for unchanged views, ``descriptor_reuse.py``;
        ``rotation``: the points' rotation before describing, ``Navigator.current_descriptor_rotation``;
        None describes camera-frame points; ``skip_labels``: classes left undescribed, zero rows, as
        the navigator fits its structure classes instead of matching them, ``Navigator.structure_labels``).

        ``segment_every`` > 1 runs the segmenter on one frame in that many; the frames between reuse
        its ``skip_labels`` masks, eroded by ``reused_mask_erode_px``, on their own depth, so they
        give the structure fit (objects only come with the segmented frames). Why: the segmenter is
        the one stage slower than the 33 ms frame interval on two cores, and a wall barely moves in
        the image from one frame to the next (docs/navigation.md "Frames the segmenter has no time for").
        After this call ``fill_stage`` is the same reuse as a stand-in first stage, for
        ``run_realtime(fill=)``: there the segmenter takes every frame it has time for, and a frame it
        would drop gets the walls of the last segmented one (needs ``skip_labels``)."""
        skip = np.asarray(skip_labels, dtype=np.int64)
        reuse_masks = _StructureMaskReuse(self.masks, skip, segment_every, reused_mask_erode_px)
        self.mask_counts = reuse_masks.counts

        def fill(frame):  # run_realtime(fill=): a frame the segmenter is too busy for, walls only
            return frame, reuse_masks.reused(frame.rgb.shape[:2])

        self.fill_stage = fill
        describe_frame = None
        if describe is not None:
            describe_frame = ReusingDescriber(
                describe, self.camera.K, reuse or DescriptorReuseConfig(enabled=False)
            )

        def segment(frame):
            return frame, reuse_masks(frame.rgb)

        def extract(item):
            frame, out = item
            segments = self.segments_from_masks(out, frame.rgb, frame.depth_m, frame.t)
            if describe_frame is not None:
                R = rotation() if rotation else None
                keep = ~np.isin(segments.labels, skip)
                if keep.all():
                    segments.descriptors = describe_frame(segments, R)
                elif keep.any():
                    d = np.asarray(describe_frame(segments.subset(keep), R), dtype=np.float32)
                    segments.descriptors = np.zeros((len(segments), d.shape[1]), np.float32)
                    segments.descriptors[keep] = d
                else:  # structure only: nothing to describe
                    segments.descriptors = np.zeros((len(segments), 0), np.float32)
            return segments

        return [segment, extract]

    def segments_from_masks(self, out: tuple, rgb: np.ndarray, depth_m: np.ndarray, t: float,
                            T_wc: np.ndarray | None = None) -> FrameSegments:  # fmt: skip
        """The mask source's output ``(masks, labels, scores[, instance ids])`` + depth -> segments."""
        from uavloc.segments.extraction import extract_segments

        masks, labels, scores = out[:3]
        ids = out[3] if len(out) > 3 else None
        segs = extract_segments(masks, labels, scores, depth_m, self.camera.K, np.eye(4), rgb, self.config,
                                self.class_names, timestamp_s=t)  # fmt: skip
        if ids is not None:  # known instance ids (ground-truth masks): kept for scoring the matches
            for s in segs:
                s.extra["instance_id"] = int(np.asarray(ids)[s.instance])
        return frame_from_extracted(segs, t, T_wc)


class _StructureMaskReuse:
    """The segmenter on one frame in ``every``; on the others, its last output's structure masks.

    Safe to call from several threads (``run_realtime``'s ``stage_workers``): the frame count and
    the kept masks are behind a lock, the segmenter runs outside it."""

    def __init__(self, masks: MaskSource, labels: np.ndarray, every: int, erode_px: int):
        if int(every) < 1:
            raise ConfigError(f"segment_every={every}: give 1 (every frame) or more")
        if int(every) > 1 and len(labels) == 0:
            raise ConfigError(
                f"segment_every={every} reuses the structure masks between segmenter runs, but no "
                "structure class is known (structure_classes / the map's class_names): set segment_every=1"
            )
        if int(erode_px) < 0:
            raise ConfigError(f"reused_mask_erode_px={erode_px}: give 0 or more pixels")
        self.masks, self.labels, self.every, self.erode_px = masks, labels, int(every), int(erode_px)
        self.counts = {"segmented": 0, "reused": 0}
        self._lock = threading.Lock()
        self._n = 0
        self._last: tuple | None = None  # the last segmenter output
        self._kept: tuple | None = None  # its structure, eroded (made when first reused)

    def __call__(self, rgb: np.ndarray) -> tuple:
        with self._lock:
            reuse = self._n % self.every != 0 and self._last is not None
            self._n += 1
        if reuse:
            return self.reused(rgb.shape[:2])
        out = self.masks(rgb)
        with self._lock:
            self._last, self._kept = out, None
            self.counts["segmented"] += 1
        return out

    def reused(self, shape: tuple[int, int]) -> tuple:
        """The last segmented frame's structure masks (none before the first, or of another size)."""
        if len(self.labels) == 0:
            raise ConfigError(
                "reusing structure masks needs the structure classes (skip_labels / the map's class_names)"
            )
        with self._lock:
            self.counts["reused"] += 1
            if self._kept is None and self._last is not None:
                self._kept = self._structure(self._last)
            kept = self._kept
        if kept is None or kept[0].shape[1:] != tuple(shape):
            return np.zeros((0, *shape), bool), np.zeros(0, np.int64), np.zeros(0, np.float32)
        return kept

    def _structure(self, out: tuple) -> tuple:
        """The structure instances of a segmenter output, masks eroded (the view moves a little)."""
        masks, labels, scores = (np.asarray(x) for x in out[:3])
        keep = np.isin(labels, self.labels)
        masks = masks[keep]
        if self.erode_px and len(masks):
            import cv2

            kernel = np.ones((2 * self.erode_px + 1, 2 * self.erode_px + 1), np.uint8)
            masks = np.stack([cv2.erode(m.astype(np.uint8), kernel).astype(bool) for m in masks])
        return masks, labels[keep], scores[keep]


def load_rgbd(frame: RgbdFrame, depth_scale: float) -> tuple[np.ndarray, np.ndarray]:
    from uavloc.instseg.rgbd_io import read_depth_png, read_rgb

    return read_rgb(frame.rgb_path), read_depth_png(frame.depth_path, depth_scale)


def frames_from_sequence(folder: str | os.PathLike, front: SegmentFrontEnd | None, masks: MaskSource | None = None,
                         extraction: dict | None = None, keep_poses: bool = True) -> tuple[list[FrameSegments], PinholeCamera]:  # fmt: skip
    """Every frame of an RGB-D sequence through the front end (``front``, or one built on ``masks``)."""
    items, camera, scale = read_rgbd_sequence(folder)
    if front is None:
        front = SegmentFrontEnd(masks, camera, extraction)
    out = []
    for it in items:
        rgb, depth = load_rgbd(it, scale)
        out.append(front(rgb, depth, it.t, it.T_wc if keep_poses else None))
    return out, camera
