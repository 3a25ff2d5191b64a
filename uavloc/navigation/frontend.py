"""The visual front end of ``uavloc navigate --frames``: RGB-D frames -> Mask R-CNN-lite (ONNX) ->
segments from masks + depth (``uavloc.segments.extraction``) -> :class:`FrameSegments` in the camera frame.

RGB-D sequence folder: ``rgb/<timestamp_ns>.png``, ``depth/<timestamp_ns>.png`` (uint16, metres =
value / ``depth_scale``) or ``.npy`` (float32 metres), and ``intrinsics.json`` (a
:class:`~uavloc.geometry.PinholeCamera` dict plus ``depth_scale``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera

from .maps import FrameSegments

__all__ = ["MaskRcnnFrontEnd", "read_rgbd_sequence", "frame_from_extracted"]


def frame_from_extracted(segments: list, t: float) -> FrameSegments:
    """Extraction ``Segment`` objects computed with ``T_wc = I`` (camera frame) -> :class:`FrameSegments`."""
    return FrameSegments.from_list(
        t, [s.points_world for s in segments], [s.label for s in segments], [s.centre_px for s in segments]
    )


def read_rgbd_sequence(
    folder: str | os.PathLike,
) -> tuple[list[tuple[int, Path, Path]], PinholeCamera, float]:
    """``([(t_ns, rgb_path, depth_path)], camera, depth_scale)`` of an RGB-D sequence folder."""
    folder = Path(folder)
    intr = folder / "intrinsics.json"
    if not intr.is_file():
        raise DataError(
            f"{folder}: no intrinsics.json; an RGB-D sequence needs rgb/, depth/ and intrinsics.json"
        )
    meta = json.loads(intr.read_text())
    camera = PinholeCamera.from_dict({k: v for k, v in meta.items() if k != "depth_scale"})
    items = []
    for rgb in sorted((folder / "rgb").glob("*.png")):
        depth = next(
            (p for p in (folder / "depth" / (rgb.stem + e) for e in (".png", ".npy")) if p.is_file()), None
        )
        if depth is None:
            raise DataError(
                f"{rgb}: no depth image beside it in {folder / 'depth'}; add it or remove the frame"
            )
        try:
            items.append((int(rgb.stem), rgb, depth))
        except ValueError:
            raise DataError(f"{rgb}: frame names must be integer nanosecond timestamps") from None
    if not items:
        raise DataError(f"{folder / 'rgb'}: no PNG frames")
    return items, camera, float(meta.get("depth_scale", 1000.0))


class MaskRcnnFrontEnd:
    """Runs an exported ``maskrcnn`` ONNX model and turns its masks into camera-frame segments."""

    def __init__(self, model_path: str | os.PathLike, camera: PinholeCamera, extraction: dict | None = None):
        from uavloc.model import load
        from uavloc.segments.extraction import ExtractionConfig

        self.model = load(model_path, family="maskrcnn")
        self.camera = camera
        self.config = ExtractionConfig.from_dict(extraction)
        self.class_names = list(getattr(self.model.metadata, "class_names", []) or [])

    def __call__(self, rgb: np.ndarray, depth_m: np.ndarray, t: float) -> FrameSegments:
        from uavloc.segments.extraction import extract_segments

        image = (np.asarray(rgb, dtype=np.float32) / 255.0).transpose(2, 0, 1)[None]
        out = self.model.run(image=image)
        labels = np.asarray(out["labels"]).astype(np.int64) - 1  # torchvision 1-based -> 0-based
        segs = extract_segments(
            out["masks"], labels, out["scores"], depth_m, self.camera.K, np.eye(4), rgb, self.config,
            self.class_names or None, timestamp_s=t,
        )  # fmt: skip
        return frame_from_extracted(segs, t)


def load_rgbd(rgb_path: Path, depth_path: Path, depth_scale: float) -> tuple[np.ndarray, np.ndarray]:
    import cv2

    bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataError(f"{rgb_path}: not a readable image")
    if depth_path.suffix == ".npy":
        depth = np.load(depth_path).astype(np.float32)
    else:
        raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16:
            raise DataError(f"{depth_path}: depth PNGs must be 16-bit (metres * depth_scale)")
        depth = raw.astype(np.float32) / depth_scale
    return bgr[:, :, ::-1].copy(), depth
