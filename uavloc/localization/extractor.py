"""The exported PiLoT feature extractor (ONNX): images in, channel-last (features, confidence) pyramids out."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import InputError

Pyramid = list[tuple[np.ndarray, np.ndarray]]  # coarse to fine: features [h,w,C], confidence [h,w]


def network_input(images: Sequence[np.ndarray]) -> np.ndarray:
    """uint8 RGB images [H,W,3] of one size -> the exported graph's ``image`` [B,3,H,W] in [0, 1]."""
    batch = np.stack(images).astype(np.float32).transpose(0, 3, 1, 2) * np.float32(1 / 255)
    return np.ascontiguousarray(batch)


class FeatureExtractor:
    """``FeatureExtractor("pilot.onnx")(images)`` -> one pyramid per image (refuses other families)."""

    def __init__(
        self,
        model: str | Path,
        providers: Sequence[str] | None = None,
        intra_op_threads: int | None = None,
    ):
        from uavloc.model import load

        # No spinning: the tracker runs this from two threads beside a renderer on the same cores.
        self.model = load(
            model, family="pilot", providers=providers, intra_op_threads=intra_op_threads, spin=False
        )
        pre = self.model.metadata.preprocessing
        self.multiple = int(pre.get("input_multiple", 8))
        self.strides = [int(s) for s in pre.get("levels", (4, 2, 1))]
        self.n_levels = len(self.strides)

    @property
    def preprocessing(self) -> dict[str, Any]:
        """What the exporter recorded: LM iterations, robust cost, damping, hypotheses, anchors."""
        return dict(self.model.metadata.preprocessing)

    def __call__(self, images: Sequence[np.ndarray]) -> list[Pyramid]:
        """Pyramids of uint8 RGB images [H,W,3] of one size (H, W multiples of the network's stride)."""
        if not images:
            return []
        shapes = {np.shape(im) for im in images}
        if len(shapes) != 1:
            raise InputError(f"images to extract together must share one size, got {sorted(shapes)}")
        H, W, *ch = shapes.pop()
        if ch != [3] or H % self.multiple or W % self.multiple:
            raise InputError(
                f"images must be RGB [H,W,3] with H and W multiples of {self.multiple}, got {(H, W, *ch)}; "
                "resize to a working size first (uavloc.localization.working_camera)"
            )
        out = self.model.run(image=network_input(images))
        pyramids = []
        for b in range(len(images)):
            levels = []
            for level in range(self.n_levels):
                f = np.ascontiguousarray(out[f"features{level}"][b].transpose(1, 2, 0))
                c = np.ascontiguousarray(out[f"confidence{level}"][b, 0])
                levels.append((f, c))
            pyramids.append(levels)
        return pyramids


class GreyExtractor:
    """Raw grey intensities as a 1-channel pyramid with confidence 1: the "LM on pixels" baseline.

    Same interface as :class:`FeatureExtractor`, so the tracker runs without a trained model
    (and the baseline of the PiLoT issue runs in the runtime too).
    """

    def __init__(self, strides: Sequence[int] = (4, 2, 1), multiple: int = 8):
        self.strides = [int(s) for s in strides]
        self.n_levels = len(self.strides)
        self.multiple = int(multiple)
        self.preprocessing: dict[str, Any] = {"robust_scale": 0.1}

    def __call__(self, images: Sequence[np.ndarray]) -> list[Pyramid]:
        import cv2

        out = []
        for image in images:
            grey = np.asarray(image, dtype=np.float32).mean(-1) * np.float32(1 / 255)
            H, W = grey.shape
            levels = []
            for s in self.strides:
                g = grey if s == 1 else cv2.resize(grey, (W // s, H // s), interpolation=cv2.INTER_AREA)
                levels.append((np.ascontiguousarray(g[..., None]), np.ones_like(g)))
            out.append(levels)
        return out
