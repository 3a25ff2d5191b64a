"""A SegMap training set from labelled RGB-D flights, made of the segments the live front end makes.

SegMap learns to recognise an object from its segments. At run time those come from the
segmenter's masks (bled edges, partial views, merged instances), not from a generator's clean
shapes, so the descriptor is best trained on the same front end's output. Each flight in the
project's RGB-D layout (``uavloc.instseg.rgbd_io``: ``rgb/``, ``depth/``, ``intrinsics.json``,
``poses.csv``) with COCO instance annotations (``annotations.json`` whose annotations carry an
``instance_id``, as ``datasets/synth/indoor.py`` writes) goes through
``uavloc.navigation.frontend.SegmentFrontEnd``. Every segment takes the identity of the annotated
instance its mask overlaps best (mask IoU >= ``min_iou``; the rest are dropped: no identity to learn).
Points are written in the world frame of the flight's poses (z up, as SegMap grids are built and as
``NavigationConfig.descriptor_frame = "world"`` describes them), in the segmappy layout, one
segment_id per (room, instance) and one duplicate_id per observation.

    python -m datasets.segmap.flights --root data/indoor --segmenter maskrcnn.onnx --out data/segmap_indoor
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.errors import DataError, InputError
from uavloc.geometry import transform_points
from uavloc.segments.segmappy_io import SegmentSet, make_manifest, write_segment_set

__all__ = [
    "CocoInstanceMasks",
    "instance_ids_by_iou",
    "FlightSegments",
    "segments_of_flights",
    "main",
]


class CocoInstanceMasks(Mapping):
    """Image stem -> (masks [K,H,W] bool, labels [K] 0-based, scores [K] = 1, instance ids [K]) of a
    flight's ``annotations.json`` (RLE or polygons, via pycocotools), decoded when a frame is asked
    for: a 30 Hz flight's masks would take gigabytes at once. ``class_names`` from its categories."""

    def __init__(self, seq: str | os.PathLike):
        path = Path(seq) / "annotations.json"
        if not path.is_file():
            raise DataError(f"{path}: missing; the flight needs COCO instance annotations with instance_id")
        try:
            coco = json.loads(path.read_text(encoding="utf-8"))
            images, annotations = coco["images"], coco["annotations"]
            self.class_names = [c["name"] for c in coco.get("categories", [])]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise DataError(f"{path}: not a COCO file ({exc}); fix: write images and annotations") from None
        by_image: dict[int, list] = {}
        for a in annotations:
            by_image.setdefault(a["image_id"], []).append(a)
        self._images = {Path(im["file_name"]).stem: (im, by_image.get(im["id"], [])) for im in images}

    def __len__(self) -> int:
        return len(self._images)

    def __iter__(self):
        return iter(self._images)

    def __getitem__(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        from pycocotools import mask as mask_utils

        im, anns = self._images[name]
        h, w = int(im["height"]), int(im["width"])
        masks = np.zeros((len(anns), h, w), bool)
        for k, a in enumerate(anns):
            seg = a["segmentation"]
            m = mask_utils.decode(mask_utils.frPyObjects(seg, h, w) if isinstance(seg, list) else seg)
            masks[k] = (m.max(axis=2) if m.ndim == 3 else m).astype(bool)
        return (
            masks,
            np.array([a["category_id"] - 1 for a in anns], dtype=np.int64),
            np.ones(len(anns)),
            np.array([a.get("instance_id", -1) for a in anns], dtype=np.int64),
        )


def instance_ids_by_iou(
    pred: np.ndarray, gt: np.ndarray, gt_ids: np.ndarray, min_iou: float = 0.5
) -> np.ndarray:
    """Annotated instance id of each predicted mask (best mask IoU >= ``min_iou``, else -1)."""
    if len(pred) == 0 or len(gt) == 0:
        return np.full(len(pred), -1, dtype=np.int64)
    a = pred.reshape(len(pred), -1).astype(np.float32)
    b = gt.reshape(len(gt), -1).astype(np.float32)
    inter = a @ b.T
    iou = inter / (a.sum(1)[:, None] + b.sum(1)[None] - inter + 1e-9)
    best = iou.argmax(1)
    return np.where(iou[np.arange(len(pred)), best] >= min_iou, np.asarray(gt_ids)[best], -1)


@dataclass
class FlightSegments:
    """What :func:`segments_of_flights` found: the set, the (flight, frame name) of each of its
    segments, and how many segments had no instance."""

    segments: SegmentSet
    sources: list[tuple[str, str]]
    class_names: list[str]
    unmatched: int
    frames: int


def segments_of_flights(
    flights: list[str | os.PathLike],
    segmenter: str | os.PathLike | None = None,
    min_iou: float = 0.5,
    extraction: dict | None = None,
    frame_step: int = 1,
    score_threshold: float = 0.5,
) -> FlightSegments:
    """World-frame segments of every ``frame_step``-th frame of each flight, with instance identities.

    ``segmenter``: an exported Mask R-CNN-lite (None: the annotated masks themselves). Flights whose
    folder names share a prefix before ``_`` (``room003_mapping``, ``room003_testing``) are one
    room, so an instance seen in both keeps one segment_id.
    """
    from uavloc.navigation.frontend import SegmentFrontEnd, load_rgbd, read_rgbd_sequence

    if frame_step < 1:
        raise InputError(f"frame_step={frame_step}: use 1 or more")
    identity: dict[tuple[str, int], int] = {}
    seen: dict[int, int] = {}
    points, sids, dids, sources, labels_of = [], [], [], [], {}
    unmatched = frames = 0
    class_names: list[str] | None = None
    model = None
    if segmenter is not None:  # one session for every flight; each flight brings its own camera
        from uavloc.instseg.segmenter import InstanceSegmenter

        model = InstanceSegmenter(segmenter, score_threshold=score_threshold)
    for seq in map(Path, flights):
        items, camera, scale = read_rgbd_sequence(seq)
        table = CocoInstanceMasks(seq)
        names = model.class_names if model is not None else table.class_names
        front = SegmentFrontEnd(None, camera, extraction, class_names=names)
        class_names = class_names or front.class_names
        room = seq.name.split("_")[0]
        for it in items[::frame_step]:
            if it.name not in table:
                raise DataError(f"{seq / 'annotations.json'}: no image entry for frame {it.name}")
            gt = table[it.name]
            rgb, depth = load_rgbd(it, scale)
            out = gt
            if model is not None:
                det = model(rgb)
                out = (
                    det.masks,
                    det.labels,
                    det.scores,
                    instance_ids_by_iou(det.masks, gt[0], gt[3], min_iou),
                )
            frame = front.segments_from_masks(out, rgb, depth, it.t)
            frames += 1
            world = transform_points(it.T_wc, frame.points)
            for s in range(len(frame)):
                iid = int(frame.instance_ids[s])
                if iid < 0:
                    unmatched += 1
                    continue
                sid = identity.setdefault((room, iid), len(identity))
                dids.append(seen.get(sid, 0))
                seen[sid] = dids[-1] + 1
                sids.append(sid)
                sources.append((seq.name, it.name))
                points.append(world[frame.offsets[s] : frame.offsets[s + 1]])
                labels_of.setdefault(sid, int(frame.labels[s]))
    if not sids:
        raise DataError(f"{', '.join(map(str, flights))}: no segment matched an annotated instance")
    label_ids = np.array(sorted(labels_of), dtype=np.int64)
    seg = SegmentSet.from_list(
        points,
        np.array(sids),
        np.array(dids),
        label_ids=label_ids,
        labels=np.array([labels_of[i] for i in label_ids], dtype=np.int64),
        positions=np.stack([p.mean(0) for p in points]),
    )
    return FlightSegments(seg, sources, list(class_names or []), unmatched, frames)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--root",
        required=True,
        help="folder of flights (each with rgb/, depth/, poses.csv, annotations.json)",
    )
    ap.add_argument("--flights", nargs="*", help="flight folder names under --root (default: every flight)")
    ap.add_argument("--segmenter", help="exported Mask R-CNN-lite .onnx (default: the annotated masks)")
    ap.add_argument(
        "--min-iou", type=float, default=0.5, help="mask IoU for a segment to take an instance's identity"
    )
    ap.add_argument("--frame-step", type=int, default=1, help="use every n-th frame")
    ap.add_argument(
        "--min-points", type=int, default=900,
        help="raw points a segment needs (the thesis's 900 is for 640x480 frames; ExtractionConfig.min_points)",
    )  # fmt: skip
    ap.add_argument("--out", required=True, help="output folder (segmappy layout + manifest.json)")
    args = ap.parse_args(argv)
    root = Path(args.root)
    try:
        names = args.flights or sorted(p.parent.name for p in root.glob("*/poses.csv"))
        if not names:
            raise DataError(f"{root}: no flight folders (*/poses.csv); fix: point --root at the flights")
        found = segments_of_flights(
            [root / n for n in names],
            args.segmenter,
            args.min_iou,
            {"min_points": args.min_points},
            args.frame_step,
        )
        manifest = make_manifest(
            frame="world",
            class_names=found.class_names,
            generator={"source": "datasets.segmap.flights", "root": str(root), "flights": names,
                       "segmenter": str(args.segmenter), "min_iou": args.min_iou, "frame_step": args.frame_step,
                       "min_points": args.min_points},
        )  # fmt: skip
        write_segment_set(args.out, found.segments, manifest=manifest)
    except (DataError, InputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    seg = found.segments
    print(
        f"{seg.n_segments} segments of {len(np.unique(seg.segment_ids))} instances from {found.frames} frames "
        f"of {len(names)} flights ({found.unmatched} without an instance dropped) -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
