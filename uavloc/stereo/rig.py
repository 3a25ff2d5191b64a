"""A calibrated camera (intrinsics + world-to-camera pose) and pixel undistortion through OpenCV.

Pixel convention (DESIGN.md): the first pixel's centre is (0, 0), which is also OpenCV's; detector box
centres convert with ``Detections.centers_px()``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from uavloc.errors import DataError, InputError
from uavloc.geometry import PinholeCamera

__all__ = ["CalibratedCamera", "undistort_pixels", "load_rig", "save_rig"]


def undistort_pixels(uv: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Undistorted pixel coordinates ``(N, 2)`` (``cv2.undistortPoints`` with ``P = K``)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if not camera.has_distortion or len(uv) == 0:
        return uv.copy()
    out = cv2.undistortPoints(uv[:, None, :], camera.K, np.asarray(camera.dist), P=camera.K)
    return out.reshape(-1, 2)


@dataclass(frozen=True)
class CalibratedCamera:
    """Intrinsics and ``T_cw`` (4x4, world to camera)."""

    camera: PinholeCamera
    T_cw: np.ndarray
    name: str = "cam"

    def __post_init__(self) -> None:
        T = np.asarray(self.T_cw, dtype=np.float64)
        if T.shape != (4, 4) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise InputError(f"camera {self.name}: T_cw must be a 4x4 rigid transform, got shape {T.shape}")
        object.__setattr__(self, "T_cw", T)

    @property
    def R(self) -> np.ndarray:
        return self.T_cw[:3, :3]

    @property
    def t(self) -> np.ndarray:
        return self.T_cw[:3, 3]

    @property
    def centre(self) -> np.ndarray:
        """Optical centre in the world, ``-R^T t``."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """3x4 projection ``K [R | t]``."""
        return self.camera.K @ self.T_cw[:3]

    def project(self, X_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted pixels ``(N, 2)`` of world points and their camera depths (``cv2.projectPoints``)."""
        X = np.asarray(X_w, dtype=np.float64).reshape(-1, 3)
        rvec, _ = cv2.Rodrigues(self.R)
        uv, _ = cv2.projectPoints(X, rvec, self.t, self.camera.K, np.asarray(self.camera.dist))
        depth = X @ self.R[2] + self.t[2]
        return uv.reshape(-1, 2), depth

    def to_dict(self) -> dict:
        return {"name": self.name, "camera": self.camera.to_dict(), "T_cw": self.T_cw.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> CalibratedCamera:
        return cls(
            PinholeCamera.from_dict(d["camera"]),
            np.asarray(d["T_cw"], dtype=np.float64),
            d.get("name", "cam"),
        )


def save_rig(path: str | os.PathLike, cameras: list[CalibratedCamera], extra: dict | None = None) -> None:
    """Cameras as JSON ``{"format": "uavloc-rig", "version": 1, "cameras": [...], ...extra}`` (atomic)."""
    from uavloc.io_atomic import write_json_atomic

    write_json_atomic(
        path,
        {"format": "uavloc-rig", "version": 1, "cameras": [c.to_dict() for c in cameras], **(extra or {})},
    )


def load_rig(path: str | os.PathLike) -> tuple[list[CalibratedCamera], dict]:
    """Read :func:`save_rig` output; returns the cameras and the whole JSON dict."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such rig file; write one with uavloc.stereo.rig.save_rig")
    try:
        d = json.loads(path.read_text())
        if d.get("format") != "uavloc-rig":
            raise ValueError("format is not 'uavloc-rig'")
        return [CalibratedCamera.from_dict(c) for c in d["cameras"]], d
    except (ValueError, KeyError, TypeError) as exc:
        raise DataError(
            f"{path}: not a uavloc rig JSON ({exc}); expected keys format, version, cameras"
        ) from None
