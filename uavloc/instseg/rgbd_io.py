"""RGB-D sequence layout (real recordings and the synthetic indoor set use the same one).

::

    <seq>/rgb/<name>.png          RGB frames
    <seq>/depth/<name>.png        uint16 depth, metres = value / depth_scale (0 = no depth)
    <seq>/intrinsics.json         {"width", "height", "fx", "fy", "cx", "cy", "dist": [k1,k2,p1,p2,k3],
                                   "depth_scale": 1000.0, "model": "pinhole"}  (RealSense-style)
    <seq>/poses.csv               timestamp_s,name,x,y,z,qw,qx,qy,qz  = T_wc (camera-to-world, world frame)
    <seq>/annotations.json        COCO instances with RLE masks (optional)

Depth is registered to the RGB image (same K). Quaternions are (w, x, y, z), Hamilton, w >= 0.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from uavloc.errors import DataError
from uavloc.geometry.camera import PinholeCamera
from uavloc.geometry.rotations import matrix_to_quat, quat_canonical, quat_to_matrix
from uavloc.io_atomic import atomic_text_file, write_json_atomic

POSES_HEADER = "timestamp_s,name,x,y,z,qw,qx,qy,qz"


@dataclass
class Intrinsics:
    """Pinhole intrinsics of an RGB-D sequence plus its depth scale (units per metre)."""

    camera: PinholeCamera
    depth_scale: float = 1000.0

    @property
    def K(self) -> np.ndarray:
        return self.camera.K

    def to_dict(self) -> dict[str, Any]:
        c = self.camera
        return {
            "model": "pinhole",
            "width": c.width,
            "height": c.height,
            "fx": c.fx,
            "fy": c.fy,
            "cx": c.cx,
            "cy": c.cy,
            "dist": [float(v) for v in c.dist],
            "depth_scale": float(self.depth_scale),
        }


def write_intrinsics(path: str | os.PathLike, intrinsics: Intrinsics) -> None:
    write_json_atomic(path, intrinsics.to_dict())


def read_intrinsics(path: str | os.PathLike) -> Intrinsics:
    """Parse ``intrinsics.json`` (one-line DataError naming the missing key)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: intrinsics file not found; fix: pass --intrinsics or add intrinsics.json")
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        dist = tuple(float(v) for v in (d.get("dist") or [0.0] * 5))
        cam = PinholeCamera(int(d["width"]), int(d["height"]), float(d["fx"]), float(d["fy"]),
                            float(d["cx"]), float(d["cy"]), dist)  # fmt: skip
        return Intrinsics(cam, float(d.get("depth_scale", 1000.0)))
    except KeyError as exc:
        raise DataError(f"{path}: no {exc} in the intrinsics; fix: write width height fx fy cx cy") from None
    except (json.JSONDecodeError, ValueError, TypeError) as exc:
        raise DataError(f"{path}: unreadable intrinsics ({exc}); fix the file") from None


def write_poses(path: str | os.PathLike, timestamps: np.ndarray, names: list[str], T_wc: np.ndarray) -> None:
    """``poses.csv`` with one row per frame (T_wc [N,4,4])."""
    q = quat_canonical(matrix_to_quat(np.asarray(T_wc)[:, :3, :3]))
    t = np.asarray(T_wc)[:, :3, 3]
    with atomic_text_file(path) as handle:
        handle.write(POSES_HEADER + "\n")
        for ts, name, p, qq in zip(timestamps, names, t, q):
            handle.write(
                f"{ts:.6f},{name},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{qq[0]:.9f},{qq[1]:.9f},{qq[2]:.9f},{qq[3]:.9f}\n"
            )


def read_poses(path: str | os.PathLike) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(timestamps [N], names [N], T_wc [N,4,4]) of a ``poses.csv``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: poses file not found; fix: pass --poses or add poses.csv")
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    if not lines or lines[0].replace(" ", "") != POSES_HEADER:
        raise DataError(f"{path}: first line must be '{POSES_HEADER}'; fix the file")
    rows = [ln.split(",") for ln in lines[1:]]
    try:
        values = np.array([[float(v) for i, v in enumerate(r) if i != 1] for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise DataError(f"{path}: non-numeric pose value ({exc}); fix the file") from None
    if values.ndim != 2 or values.shape[1:] != (8,):
        raise DataError(f"{path}: every row needs 9 fields ({POSES_HEADER}); fix the file")
    bad = ~np.all(np.isfinite(values), axis=1) | (np.linalg.norm(values[:, 4:8], axis=1) < 1e-9)
    if np.any(bad):
        row = int(np.argmax(bad)) + 2
        raise DataError(f"{path}: line {row} has a NaN/inf value or a zero quaternion; fix or drop that pose")
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = quat_to_matrix(values[:, 4:8] / np.linalg.norm(values[:, 4:8], axis=1, keepdims=True))
    T[:, :3, 3] = values[:, 1:4]
    return values[:, 0], [r[1] for r in rows], T


def write_depth_png(path: str | os.PathLike, depth_m: np.ndarray, depth_scale: float = 1000.0) -> None:
    """float metres (0/NaN = none) -> uint16 PNG (values beyond 65.535 m at mm scale become 0)."""
    from uavloc.io_atomic import write_bytes_atomic

    d = np.nan_to_num(np.asarray(depth_m, np.float64), nan=0.0) * depth_scale
    raw = np.where((d > 0) & (d < 65535.5), np.rint(d), 0).astype(np.uint16)
    ok, buf = cv2.imencode(".png", raw)
    if not ok:
        raise DataError(f"{path}: PNG encoding failed")
    write_bytes_atomic(path, buf.tobytes())


def read_depth_png(path: str | os.PathLike, depth_scale: float = 1000.0) -> np.ndarray:
    """uint16 depth PNG -> float32 metres [H, W] (0 = no depth)."""
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise DataError(f"{path}: missing or unreadable depth image; fix the path")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise DataError(f"{path}: expected a single-channel 16-bit PNG, got {raw.dtype} {raw.shape}")
    return (raw.astype(np.float32) / np.float32(depth_scale)).astype(np.float32)


def read_rgb(path: str | os.PathLike) -> np.ndarray:
    """RGB uint8 [H, W, 3] of an image file."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"{path}: missing or not a readable image; fix the path")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def write_rgb(path: str | os.PathLike, rgb: np.ndarray) -> None:
    from uavloc.io_atomic import write_bytes_atomic

    ok, buf = cv2.imencode(Path(path).suffix or ".png", cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise DataError(f"{path}: image encoding failed")
    write_bytes_atomic(path, buf.tobytes())
