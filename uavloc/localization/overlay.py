"""AR overlay video: the map rendered at each estimated pose, blended over the query frame.

Rendered after the flight (one extra render per frame), so it never slows the tracker down. Map
edges (Canny on the render) are drawn in green for accepted frames and red for rejected ones, so a
misaligned estimate is visible at a glance.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from uavloc.errors import DataError
from uavloc.localization.working_size import to_working


def overlay_frame(
    query: np.ndarray, render_rgb: np.ndarray, accepted: bool, alpha: float = 0.35
) -> np.ndarray:
    """Query (working size, RGB) with the render blended in and its edges drawn."""
    out = cv2.addWeighted(query, 1 - alpha, render_rgb, alpha, 0.0)
    edges = cv2.Canny(cv2.cvtColor(render_rgb, cv2.COLOR_RGB2GRAY), 60, 160) > 0
    out[edges] = (40, 220, 40) if accepted else (230, 40, 40)
    return out


def write_overlay_video(result, frames, render, path: Path, fps: float = 10.0) -> Path:
    """Write ``path`` (.mp4 or .avi) from the tracker's rows, the frames it saw and ``render(camera, T_cw)``."""
    fourcc = cv2.VideoWriter_fourcc(*("mp4v" if path.suffix.lower() == ".mp4" else "MJPG"))
    cam = result.camera
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    writer = cv2.VideoWriter(str(tmp), fourcc, float(fps), (cam.width, cam.height))
    if not writer.isOpened():
        raise DataError(f"{path}: OpenCV cannot write this video format; use .mp4 or .avi")
    try:
        for row, frame in zip(result.rows, frames):
            image, _ = frame.read()
            query = (
                np.zeros((cam.height, cam.width, 3), np.uint8) if image is None else to_working(image, cam)
            )
            try:
                rgb = render(cam, row.T_cw).rgb
            except Exception:  # a pose off the map: show the bare frame
                rgb = query
            writer.write(cv2.cvtColor(overlay_frame(query, rgb, row.accepted), cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    tmp.replace(path)
    return path
