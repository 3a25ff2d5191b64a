"""LandNet training augmentation (papers/004 Sec. 4.1): rotation, crop, colour jitter, IR-like grey, fog.

Rotation, crop and the resize to the network size are one affine warp (`cv2.warpAffine`); colour
jitter, grey and fog are whole-array numpy operations on the small output image. The pose label is
left unchanged, as in the paper: the geometric jitter is kept small (a few degrees, >= 85 % crops)
so that it acts as a regulariser rather than a different viewpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

LUMA = np.array([0.299, 0.587, 0.114], np.float32)


@dataclass(frozen=True)
class LandingAugment:
    """Probabilities and ranges of every augmentation; all off gives a plain resize."""

    rotation_deg: float = 3.0  # uniform in [-r, r] about the image centre
    crop_scale: tuple[float, float] = (0.85, 1.0)  # side of the crop as a fraction of the image
    brightness: float = 0.3  # factor uniform in [1-b, 1+b]
    contrast: float = 0.3
    saturation: float = 0.3
    grey_p: float = 0.2  # IR-like: luminance, a random gamma, replicated to 3 channels
    fog_p: float = 0.2  # blend towards a haze colour, denser towards the horizon (top)
    fog_density: tuple[float, float] = (0.2, 0.6)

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
        self, img: np.ndarray, size_wh: tuple[int, int], rng: np.random.Generator | None
    ) -> np.ndarray:
        """uint8 RGB HxWx3 -> float32 RGB in [0, 1] of ``size_wh``; ``rng=None`` = evaluation (resize only)."""
        out_w, out_h = size_wh
        h, w = img.shape[:2]
        if rng is None:
            interp = cv2.INTER_AREA if (out_w < w or out_h < h) else cv2.INTER_LINEAR
            out = img if (w, h) == (out_w, out_h) else cv2.resize(img, (out_w, out_h), interpolation=interp)
            return out.astype(np.float32) / 255.0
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
        return self.photometric(out, rng)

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
