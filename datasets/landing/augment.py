"""LandNet training augmentation (papers/004 Sec. 4.1): rotation, crop, colour jitter, IR-like grey, fog.

Two kinds of geometric jitter (``geometry``):

* ``"image"`` (the paper): rotation, crop and the resize to the network size are one affine warp
  (`cv2.warpAffine`) and the pose label is left unchanged. That label is then wrong by the jitter: a
  crop of side ``s`` looks like the camera ``(1 - s)`` of the range closer (at 515 ft on a 3 deg glide,
  up to 450 m along track for ``s = 0.85``), its offset and the rotation like a turned camera.
* ``"camera"`` (ours): a random rotation of the camera about its centre (roll about the optical axis,
  pan and tilt), warped exactly through the lens model (`cv2.remap`, distortion included) and applied
  to the label as well (``R_wc' = R_wc R``; the centre, so the position label, does not move). The
  network sees new attitudes with their true labels instead of the same pose with a wrong one. A
  zoom has no such exact form, so this mode takes no crop.

Colour jitter, grey and fog are whole-array numpy operations on the small output image.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from uavloc.errors import ConfigError
from uavloc.geometry import PinholeCamera, euler_to_matrix

LUMA = np.array([0.299, 0.587, 0.114], np.float32)


@dataclass(frozen=True)
class LandingAugment:
    """Probabilities and ranges of every augmentation; all off gives a plain resize."""

    # The default is the label-exact jitter of configs/data/landing_synth.yaml (measured in
    # docs/landnet.md); the paper's is geometry="image", rotation_deg=3, crop_scale=(0.85, 1).
    geometry: str = "camera"  # "image": affine, label unchanged (paper); "camera": turned camera + label
    rotation_deg: float = 3.0  # uniform in [-r, r] about the image centre ("camera": the optical axis)
    crop_scale: tuple[float, float] = (1.0, 1.0)  # side of the crop as a fraction of the image ("image")
    pan_tilt_deg: float = 2.0  # "camera": pan and tilt, each uniform in [-p, p]
    brightness: float = 0.3  # factor uniform in [1-b, 1+b]
    contrast: float = 0.3
    saturation: float = 0.3
    grey_p: float = 0.2  # IR-like: luminance, a random gamma, replicated to 3 channels
    fog_p: float = 0.2  # blend towards a haze colour, denser towards the horizon (top)
    fog_density: tuple[float, float] = (0.2, 0.6)

    def __post_init__(self) -> None:
        if self.geometry not in ("image", "camera"):
            raise ConfigError(f"data.augment.geometry={self.geometry!r}: use 'image' or 'camera'")
        if self.geometry == "camera" and tuple(self.crop_scale) != (1.0, 1.0):
            raise ConfigError(
                f"data.augment.crop_scale={list(self.crop_scale)} with geometry=camera: a zoom has no exact "
                "pose label; set data.augment.crop_scale=[1.0,1.0] (pan_tilt_deg moves the view instead)"
            )

    def affine(self, w: int, h: int, out_w: int, out_h: int, rng: np.random.Generator | None) -> np.ndarray:
        """2x3 map from output pixels' source: rotate + crop (+ resize) about a random centre."""
        if rng is None:
            s, angle, cx, cy = 1.0, 0.0, (w - 1) / 2, (h - 1) / 2
        else:
            s = rng.uniform(*self.crop_scale)
            angle = rng.uniform(-self.rotation_deg, self.rotation_deg)
            cx = (w - 1) / 2 + rng.uniform(-0.5, 0.5) * (1 - s) * w
            cy = (h - 1) / 2 + rng.uniform(-0.5, 0.5) * (1 - s) * h
        # output pixel (u, v) -> source: centre, scale to the crop, rotate, move to (cx, cy).
        sx, sy = s * w / out_w, s * h / out_h
        a = np.radians(angle)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        A = R @ np.diag([sx, sy])
        t = np.array([cx, cy]) - A @ np.array([(out_w - 1) / 2, (out_h - 1) / 2])
        return np.concatenate([A, t[:, None]], 1)

    def __call__(
        self,
        img: np.ndarray,
        size_wh: tuple[int, int],
        rng: np.random.Generator | None,
        camera: PinholeCamera | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """uint8 RGB HxWx3 -> (float32 RGB in [0, 1] of ``size_wh``, ``R`` camera' -> camera 3x3).

        ``rng=None`` = evaluation (resize only, ``R`` = identity). ``geometry="camera"`` needs the
        image's ``camera``; the label of the output is ``R_wc @ R``.
        """
        out_w, out_h = size_wh
        h, w = img.shape[:2]
        R = np.eye(3)
        if rng is None or self.geometry == "camera":
            interp = cv2.INTER_AREA if (out_w < w or out_h < h) else cv2.INTER_LINEAR
            out = img if (w, h) == (out_w, out_h) else cv2.resize(img, (out_w, out_h), interpolation=interp)
            if rng is None:
                return out.astype(np.float32) / 255.0, R
            if self.rotation_deg == 0 and self.pan_tilt_deg == 0:  # no turn: skip the resampling
                return self.photometric(out.astype(np.float32) / 255.0, rng), R
            if camera is None:
                raise ConfigError("data.augment.geometry=camera needs each frame's camera intrinsics")
            R = self.camera_rotation(rng)
            map_xy = _rotated_view_map(camera.resized(out_w, out_h), R)
            out = cv2.remap(out, map_xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            return self.photometric(out.astype(np.float32) / 255.0, rng), R
        M = self.affine(w, h, out_w, out_h, rng)
        out = (
            cv2.warpAffine(
                img,
                M,
                (out_w, out_h),
                flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REFLECT,
            ).astype(np.float32)
            / 255.0
        )
        return self.photometric(out, rng), R

    def camera_rotation(self, rng: np.random.Generator) -> np.ndarray:
        """Random ``R`` (new camera -> old): roll about z (optical axis), pan about y, tilt about x."""
        roll = rng.uniform(-self.rotation_deg, self.rotation_deg)
        pan, tilt = rng.uniform(-self.pan_tilt_deg, self.pan_tilt_deg, 2)
        return euler_to_matrix(np.radians([roll, pan, tilt]), "ZYX")

    def photometric(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Brightness, contrast, saturation jitter; then IR-like grey and fog with their probabilities."""
        x = x * rng.uniform(1 - self.brightness, 1 + self.brightness)
        grey = x @ LUMA
        x = (x - grey.mean()) * rng.uniform(1 - self.contrast, 1 + self.contrast) + grey.mean()
        grey = x @ LUMA
        x = grey[..., None] + (x - grey[..., None]) * rng.uniform(1 - self.saturation, 1 + self.saturation)
        x = np.clip(x, 0.0, 1.0)
        if rng.random() < self.grey_p:
            g = np.clip(x @ LUMA, 0.0, 1.0) ** rng.uniform(0.7, 1.4)
            x = np.repeat(g[..., None], 3, axis=-1)
        if rng.random() < self.fog_p:
            rows = np.linspace(1.0, 0.3, x.shape[0], dtype=np.float32)[:, None, None]  # denser at the top
            k = rng.uniform(*self.fog_density) * rows
            haze = np.float32(rng.uniform(0.65, 0.9))
            x = x * (1 - k) + haze * k
        return np.clip(x, 0.0, 1.0).astype(np.float32)


def _rotated_view_map(camera: PinholeCamera, R: np.ndarray) -> np.ndarray:
    """``cv2.remap`` map (HxWx2 float32) of the view of ``camera`` turned by ``R`` (new -> old camera).

    Each output pixel's ray (lens model undone) is rotated into the old camera and projected through
    the lens again; rays the model cannot invert land outside the image (border fill).
    """
    rays = _pixel_rays(camera)
    src, valid = camera.project(rays @ R.T)
    src = np.where((valid & np.isfinite(src).all(-1))[..., None], src, -1e4)
    return src.astype(np.float32)


@functools.lru_cache(maxsize=16)
def _pixel_rays(camera: PinholeCamera) -> np.ndarray:
    """HxWx3 rays (z = 1) of every pixel of ``camera``, cached: the lens inversion is iterative."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
    xn = camera.pixel_to_normalized(np.stack([u, v], -1))
    return np.concatenate([np.nan_to_num(xn, nan=1e4), np.ones(xn.shape[:-1] + (1,))], -1)
