"""Run an exported LandNet/PoseNet model on camera frames and return camera and aircraft poses.

The model file carries its input size, normalisation and the runway it was trained for (metadata
``preprocessing.runway``), so only the images and the mount calibration are needed here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from uavloc import model as model_io
from uavloc.errors import InputError
from uavloc.landing.calibration import Calibration, read_calibration
from uavloc.landing.pose import (
    AircraftPose,
    T_rc_from_outputs,
    aircraft_T_rb,
    camera_as_forward_body,
    to_wgs84,
)
from uavloc.landing.runway import Runway

FAMILY = "landnet"


@dataclass
class LandingEstimate:
    """Per-frame results: camera and aircraft poses in the runway frame and in WGS84."""

    T_rc: np.ndarray  # [N,4,4] camera -> runway frame
    T_rb: np.ndarray  # [N,4,4] aircraft body -> runway frame
    camera: AircraftPose  # camera centre in WGS84, attitude of its forward FRD frame (x = optical axis)
    aircraft: AircraftPose


class LandingEstimator:
    """ONNX LandNet + calibration -> poses; ``estimate(images)`` takes RGB uint8 HxWx3 frames."""

    def __init__(
        self,
        model: str | Path,
        calibration: str | Path | Calibration,
        batch_size: int = 8,
        runway: dict | None = None,
    ):
        self.model = model_io.load(model, family=FAMILY)
        meta = self.model.metadata
        pre, norm = meta.preprocessing, meta.normalization
        self.width, self.height = (int(v) for v in pre["resize"])
        self.mean = np.asarray(norm["mean"], np.float32)
        self.std = np.asarray(norm["std"], np.float32)
        self.scale = np.float32(norm.get("scale", 1 / 255))
        self.runway = Runway.from_dict(
            runway or pre.get("runway"), f"{self.model.path} metadata (or --runway)"
        )
        self.calibration = (
            calibration if isinstance(calibration, Calibration) else read_calibration(calibration)
        )
        self.batch_size = max(int(batch_size), 1)

    def preprocess(self, images: list[np.ndarray]) -> np.ndarray:
        """RGB uint8 frames -> ``[N,3,H,W]`` float32 as in training (area resize, ImageNet normalisation)."""
        out = np.empty((len(images), 3, self.height, self.width), np.float32)
        for i, img in enumerate(images):
            img = np.asarray(img)
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise InputError(f"frame {i}: expected RGB uint8 HxWx3, got {img.dtype} {list(img.shape)}")
            if img.shape[:2] != (self.height, self.width):
                interp = cv2.INTER_AREA if img.shape[0] > self.height else cv2.INTER_LINEAR
                img = cv2.resize(img, (self.width, self.height), interpolation=interp)
            out[i] = ((img.astype(np.float32) * self.scale - self.mean) / self.std).transpose(2, 0, 1)
        return out

    def predict(self, images: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Raw outputs: camera centres ``[N,3]`` (runway frame, m) and quaternions ``[N,4]`` (R_wc)."""
        pos, quat = [], []
        for k in range(0, len(images), self.batch_size):
            out = self.model.run(image=self.preprocess(images[k : k + self.batch_size]))
            pos.append(out["position"])
            quat.append(out["quaternion"])
        return np.concatenate(pos).astype(np.float64), np.concatenate(quat).astype(np.float64)

    def estimate(self, images: list[np.ndarray]) -> LandingEstimate:
        if not len(images):
            raise InputError("no frames to estimate")
        p, q = self.predict(images)
        return self.from_outputs(p, q)

    def from_outputs(self, position: np.ndarray, quaternion: np.ndarray) -> LandingEstimate:
        T_rc = T_rc_from_outputs(position, quaternion)
        T_rb = aircraft_T_rb(T_rc, self.calibration.T_bc)
        return LandingEstimate(
            T_rc, T_rb, to_wgs84(self.runway, camera_as_forward_body(T_rc)), to_wgs84(self.runway, T_rb)
        )

    def describe(self) -> dict[str, Any]:
        return {
            "model": str(self.model.path),
            "input": [self.height, self.width],
            "runway": self.runway.to_dict(),
        }
