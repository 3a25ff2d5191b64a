"""Frame sources (a video file, a folder of images, image files) and an annotated-video writer (OpenCV)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from uavloc.detect.types import Detections
from uavloc.errors import DataError, MissingFileError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm")


def _image_files(inputs: Sequence[str | os.PathLike]) -> list[Path] | None:
    files: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            files += sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
        elif p.suffix.lower() in IMAGE_SUFFIXES:
            if not p.is_file():
                raise DataError(f"{p}: no such image")
            files.append(p)
        else:
            return None
    return files


def frame_rate(inputs: Sequence[str | os.PathLike], default: float = 30.0) -> float:
    """The source video's frame rate (``default`` for image lists)."""
    if len(inputs) == 1 and Path(inputs[0]).suffix.lower() in VIDEO_SUFFIXES:
        capture = cv2.VideoCapture(str(inputs[0]))
        fps = capture.get(cv2.CAP_PROP_FPS)
        capture.release()
        if fps and np.isfinite(fps) and fps > 0:
            return float(fps)
    return default


def iter_frames(
    inputs: Sequence[str | os.PathLike], max_frames: int | None = None
) -> Iterator[tuple[int, str, np.ndarray]]:
    """Yield ``(frame number from 1, name, RGB uint8 frame)`` of one video or of images (sorted)."""
    if not inputs:
        raise DataError("no input given: pass a video file, an image folder or image files")
    files = _image_files(inputs)
    if files is None:
        if len(inputs) != 1:
            raise DataError(f"{list(map(str, inputs))}: pass one video, or image files/folders (not both)")
        path = Path(inputs[0])
        if not path.is_file():
            if path.suffix.lower() in VIDEO_SUFFIXES:
                raise MissingFileError(f"{path}: no such video file")
            raise MissingFileError(
                f"{path}: no such file or folder; pass a video file, an image folder or image files"
            )
        capture = cv2.VideoCapture(str(path))
        if not capture.isOpened():
            raise DataError(f"{path}: OpenCV cannot open it as a video; convert it to mp4 (H.264)")
        try:
            number = 0
            while max_frames is None or number < max_frames:
                ok, frame = capture.read()
                if not ok:
                    break
                number += 1
                yield number, f"{path.stem}:{number}", cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        finally:
            capture.release()
        if number == 0:
            raise DataError(f"{path}: no frame could be decoded")
        return
    if not files:
        raise DataError(f"{list(map(str, inputs))}: no images ({', '.join(IMAGE_SUFFIXES)}) found")
    for number, path in enumerate(files[:max_frames] if max_frames else files, start=1):
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise DataError(f"{path}: not a readable image; remove it or replace it")
        yield number, path.name, cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


_PALETTE = np.array(
    [[255, 56, 56], [56, 220, 90], [60, 130, 255], [255, 178, 29], [200, 60, 255], [0, 210, 210]], np.uint8
)


def draw_detections(
    image_rgb: np.ndarray, detections: Detections, track_ids: np.ndarray | None = None
) -> np.ndarray:
    """A copy of the frame with boxes, class names and scores drawn (RGB uint8)."""
    out = np.ascontiguousarray(image_rgb.copy())
    names = detections.names()
    thickness = max(1, round(min(out.shape[:2]) / 400))
    for i, (box, score, cls) in enumerate(zip(detections.boxes_xyxy, detections.scores, detections.classes)):
        colour = tuple(int(c) for c in _PALETTE[int(cls) % len(_PALETTE)])
        x1, y1, x2, y2 = (int(round(v)) for v in box)
        cv2.rectangle(out, (x1 - 1, y1 - 1), (x2 + 1, y2 + 1), colour, thickness)
        label = (
            f"{names[i]} {score:.2f}" if track_ids is None else f"{names[i]} #{int(track_ids[i])} {score:.2f}"
        )
        cv2.putText(out, label, (x1, max(10, y1 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1, cv2.LINE_AA)
    return out


class AnnotatedVideoWriter:
    """Writes RGB frames to an mp4 (mp4v) beside the target and renames it into place on close (atomic)."""

    def __init__(self, path: str | os.PathLike, fps: float):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.path.stem}.", suffix=self.path.suffix or ".mp4", dir=self.path.parent
        )
        os.close(fd)
        self._tmp = Path(tmp)
        self.fps = float(fps)
        self._writer: cv2.VideoWriter | None = None

    def write(self, frame_rgb: np.ndarray) -> None:
        if self._writer is None:
            h, w = frame_rgb.shape[:2]
            self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise DataError(f"{self.path}: OpenCV cannot write this video; use an .mp4 or .avi name")
        self._writer.write(cv2.cvtColor(frame_rgb, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp made it 0600
            os.replace(self._tmp, self.path)
        else:
            with contextlib.suppress(FileNotFoundError):
                self._tmp.unlink()

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        with contextlib.suppress(FileNotFoundError):
            self._tmp.unlink()
