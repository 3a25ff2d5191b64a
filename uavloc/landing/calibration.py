"""The landing format's ``calibration.json``: camera intrinsics/distortion and the camera-to-body mount.

Layout (written by `datasets.synth.approach.LandNetCalibration.to_dict`, LandNet's Table 2)::

    {"camera": {"model": "opencv_pinhole", "width", "height", "fx", "fy", "cx", "cy", "dist": [k1,k2,p1,p2,k3]},
     "camera_to_body": {"R_bc": 3x3, "lever_arm_m": [fwd, right, down], ...}}

``x_b = R_bc x_c + t_bc``: camera (OpenCV axes) to body FRD with the lever arm in the body, metres.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera, make_pose


@dataclass(frozen=True)
class Calibration:
    camera: PinholeCamera
    R_bc: np.ndarray
    t_bc: np.ndarray

    @property
    def T_bc(self) -> np.ndarray:
        return make_pose(self.R_bc, self.t_bc)


def read_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration file; each problem is one line naming the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such calibration file; pass the landing sequence's calibration.json")
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    try:
        camera = PinholeCamera.from_dict(d["camera"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: 'camera' needs width, height, fx, fy, cx, cy (+dist) ({exc})") from None
    try:
        R = np.asarray(d["camera_to_body"]["R_bc"], np.float64).reshape(3, 3)
        t = np.asarray(d["camera_to_body"]["lever_arm_m"], np.float64).reshape(3)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: camera_to_body.R_bc (3x3) and lever_arm_m (3) required ({exc})") from None
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise DataError(f"{path}: camera_to_body holds NaN/inf")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise DataError(f"{path}: camera_to_body.R_bc is not a rotation (R^T R != I or det < 0)")
    return Calibration(camera, R, t)
