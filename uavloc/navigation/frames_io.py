"""A sequence of per-frame segments in one ``.npz`` (what the visual front end produced), so runs can be
repeated without the segmenter: flat points with per-frame and per-segment offsets, labels, mask
centres, optional descriptors, instance ids and reference poses, the camera and the time origin."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera
from uavloc.io_atomic import atomic_write

from .maps import FrameSegments

__all__ = ["save_frames", "load_frames", "FRAMES_FORMAT"]

FRAMES_FORMAT = "uavloc-frame-segments"


def save_frames(
    path: str | os.PathLike, frames: list[FrameSegments], camera: PinholeCamera, t0_ns: int = 0
) -> Path:
    """Write ``frames`` (times in s since ``t0_ns``) atomically."""
    n_seg = np.array([len(f) for f in frames], dtype=np.int64)
    has_desc = all(f.descriptors is not None for f in frames) and len(frames) > 0
    dim = next((f.descriptors.shape[1] for f in frames if f.descriptors is not None), 0)
    header = {
        "format": FRAMES_FORMAT,
        "version": 1,
        "units": "m",
        "camera": camera.to_dict(),
        "t0_ns": int(t0_ns),
    }
    arrays = dict(
        header=np.array(json.dumps(header)),
        t=np.array([f.t for f in frames]),
        segments_per_frame=n_seg,
        points_per_segment=np.concatenate([np.diff(f.offsets) for f in frames]) if frames else np.zeros(0, np.int64),
        points=np.concatenate([f.points for f in frames]) if frames else np.zeros((0, 3)),
        labels=np.concatenate([f.labels for f in frames]) if frames else np.zeros(0, np.int64),
        centres_px=np.concatenate([f.centres_px for f in frames]) if frames else np.zeros((0, 2)),
        instance_ids=np.concatenate([f.instance_ids for f in frames]) if frames else np.zeros(0, np.int64),
        T_wc=np.stack([f.T_wc if f.T_wc is not None else np.full((4, 4), np.nan) for f in frames]) if frames else np.zeros((0, 4, 4)),
    )  # fmt: skip
    if has_desc:
        arrays["descriptors"] = np.concatenate([f.descriptors.reshape(-1, dim) for f in frames]).astype(
            np.float32
        )
    path = Path(path)
    with atomic_write(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)
    return path


def load_frames(path: str | os.PathLike) -> tuple[list[FrameSegments], PinholeCamera, int]:
    """Read a file of :func:`save_frames`: ``(frames, camera, t0_ns)``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such frame-segments file")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            a = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"{path}: not a frame-segments .npz ({exc})") from None
    if header.get("format") != FRAMES_FORMAT:
        raise DataError(f"{path}: format {header.get('format')!r}, expected {FRAMES_FORMAT!r}")
    camera = PinholeCamera.from_dict(header["camera"])
    seg_off = np.r_[0, np.cumsum(a["segments_per_frame"])]
    pt_off = np.r_[0, np.cumsum(a["points_per_segment"])]
    frames = []
    for i, t in enumerate(a["t"]):
        s0, s1 = seg_off[i], seg_off[i + 1]
        p0, p1 = pt_off[s0], pt_off[s1]
        T = a["T_wc"][i]
        frames.append(
            FrameSegments(
                float(t),
                a["points"][p0:p1],
                pt_off[s0 : s1 + 1] - p0,
                a["labels"][s0:s1],
                a["centres_px"][s0:s1],
                descriptors=a["descriptors"][s0:s1] if "descriptors" in a else None,
                instance_ids=a["instance_ids"][s0:s1],
                T_wc=None if np.isnan(T).any() else T,
            )  # fmt: skip
        )
    return frames, camera, int(header.get("t0_ns", 0))
