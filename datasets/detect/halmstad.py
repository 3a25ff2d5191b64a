"""Convert the Halmstad drone-detection clips (``../shared/data/halmstad``) to YOLO + COCO, split by clip.

Source: ``videos/{IR,V}_<CLASS>_<NNN>.mp4`` and ``labels/<clip>_LABELS.csv`` rows
``frame,label,x,y,width,height`` (pixels, top-left origin; a frame without rows has no target).
Every ``frame_step``-th frame is written as ``images/<clip>/<frame>.jpg`` with its YOLO label file;
clips (never frames) are assigned to train/val/test, stratified by class so every split sees every
class, with a seeded shuffle. ``data.yaml`` lists the splits (Ultralytics reads it unchanged) and
``annotations_<split>.json`` holds the same boxes in COCO form. One output folder per modality
(IR thermal 320x256, V visible 640x512): the two are trained and reported separately.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from datasets.datamodule import split_groups
from datasets.detect.coco_format import write_coco
from datasets.detect.records import DetRecord
from datasets.detect.yolo_format import MANIFEST, write_manifest, write_yolo_labels
from uavloc.errors import DataError

CLASS_NAMES = ("drone", "bird", "airplane", "helicopter")
CLIP_PATTERN = re.compile(r"^(IR|V)_([A-Z]+)_(\d+)$")


@dataclass
class HalmstadJob:
    """What to convert: ``modality`` IR or V, every ``frame_step``-th frame, at most ``max_frames_per_clip``."""

    source: str
    out: str
    modality: str = "IR"
    frame_step: int = 5
    max_frames_per_clip: int | None = None
    max_clips_per_class: int | None = None
    split_fractions: Sequence[float] = (0.6, 0.2, 0.2)
    split_seed: int = 0
    jpeg_quality: int = 95


def list_clips(source: Path, modality: str) -> list[str]:
    """Clip names of one modality that have both a video and a label CSV, sorted."""
    if modality not in ("IR", "V"):
        raise DataError(f"modality={modality!r}: choose IR (thermal) or V (visible)")
    videos = source / "videos"
    if not videos.is_dir():
        raise DataError(f"{source}: no videos/ folder; pass the Halmstad folder (../shared/data/halmstad)")
    clips = []
    for video in sorted(videos.glob(f"{modality}_*.mp4")):
        if CLIP_PATTERN.match(video.stem) and (source / "labels" / f"{video.stem}_LABELS.csv").is_file():
            clips.append(video.stem)
    if not clips:
        raise DataError(f"{source}: no {modality}_*.mp4 clips with labels/<clip>_LABELS.csv")
    return clips


def read_labels_csv(path: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """frame -> (boxes xyxy [N,4] px, classes [N]) of one Halmstad CSV; unknown labels are an error."""
    rows: dict[int, list[tuple[list[float], int]]] = {}
    for line_no, line in enumerate(path.read_text().splitlines(), 1):
        parts = [p.strip() for p in line.split(",")]
        if len(parts) < 6 or not parts[0].lstrip("-").isdigit():
            continue  # header or blank line
        label = parts[1].lower()
        if label not in CLASS_NAMES:
            raise DataError(f"{path}:{line_no}: unknown label {parts[1]!r}; expected one of {CLASS_NAMES}")
        x, y, w, h = (float(v) for v in parts[2:6])
        rows.setdefault(int(parts[0]), []).append(([x, y, x + w, y + h], CLASS_NAMES.index(label)))
    return {
        f: (np.asarray([b for b, _ in v], np.float32), np.asarray([c for _, c in v], np.int64))
        for f, v in rows.items()
    }


def split_clips(clips: Sequence[str], fractions: Sequence[float], seed: int) -> dict[str, list[str]]:
    """Clips to train/val/test, stratified by class (each class's clips split on their own)."""
    out: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    by_class: dict[str, list[str]] = {}
    for clip in clips:
        by_class.setdefault(CLIP_PATTERN.match(clip).group(2), []).append(clip)
    for k, (_, members) in enumerate(sorted(by_class.items())):
        if len(members) < 3:
            out["train"] += members
            continue
        groups = split_groups(members, fractions, seed + k)
        for split, names in groups.items():
            out[split] += [str(n) for n in names]
    return {s: sorted(v) for s, v in out.items()}


def convert_clip(source: Path, root: Path, clip: str, job: HalmstadJob) -> list[DetRecord]:
    """Write the sampled frames of one clip; returns their records (image paths under ``root``)."""
    labels = read_labels_csv(source / "labels" / f"{clip}_LABELS.csv")
    capture = cv2.VideoCapture(str(source / "videos" / f"{clip}.mp4"))
    if not capture.isOpened():
        raise DataError(f"{source / 'videos' / clip}.mp4: OpenCV cannot open the video")
    records = []
    frame_index = -1
    folder = root / "images" / clip
    folder.mkdir(parents=True, exist_ok=True)
    try:
        while True:
            if not capture.grab():
                break
            frame_index += 1
            if frame_index % job.frame_step:
                continue
            ok, frame = capture.retrieve()
            if not ok:
                break
            h, w = frame.shape[:2]
            boxes, classes = labels.get(frame_index, (np.zeros((0, 4), np.float32), np.zeros(0, np.int64)))
            boxes = boxes.copy()
            boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, w)
            boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, h)
            keep = (boxes[:, 2] - boxes[:, 0] >= 1) & (boxes[:, 3] - boxes[:, 1] >= 1)
            path = folder / f"{frame_index:05d}.jpg"
            ok, data = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, job.jpeg_quality])
            path.write_bytes(data.tobytes())
            record = DetRecord(path, w, h, boxes[keep], classes[keep], clip)
            write_yolo_labels(root, record)
            records.append(record)
            if job.max_frames_per_clip and len(records) >= job.max_frames_per_clip:
                break
    finally:
        capture.release()
    return records


def convert_halmstad(job: HalmstadJob) -> Path:
    """Run the conversion; returns the output root (with data.yaml). Rerunning overwrites."""
    source, root = Path(job.source), Path(job.out)
    clips = list_clips(source, job.modality)
    if job.max_clips_per_class:
        kept: dict[str, list[str]] = {}
        for clip in clips:
            kept.setdefault(CLIP_PATTERN.match(clip).group(2), []).append(clip)
        clips = sorted(c for v in kept.values() for c in v[: job.max_clips_per_class])
    splits = split_clips(clips, job.split_fractions, job.split_seed)
    records: dict[str, list[DetRecord]] = {}
    for clip in clips:
        records[clip] = convert_clip(source, root, clip, job)
    image_id = 1
    split_images: dict[str, list[str]] = {}
    for split, names in splits.items():
        rs = [r for clip in names for r in records[clip]]
        for r in rs:
            r.image_id = image_id
            image_id += 1
        split_images[split] = [str(r.image.relative_to(root)) for r in rs]
        write_coco(root / f"annotations_{split}.json", rs, CLASS_NAMES, root / "images")
    sizes = {clip: [rs[0].width, rs[0].height] for clip, rs in records.items() if rs}
    extra = {
        "source": "Halmstad drone-detection dataset (Svanstrom et al., CC0 1.0)",
        "modality": job.modality,
        "frame_step": job.frame_step,
        "split_by": "clip (stratified by class)",
        "clips": splits,
        "image_sizes": sizes,
        "format_version": 1,
    }
    write_manifest(root, CLASS_NAMES, split_images, extra)
    return root


def is_converted(root: Path) -> bool:
    return (Path(root) / MANIFEST).is_file()
