"""Global (camera) motion compensation: sparse optical flow + RANSAC partial affine, as BoT-SORT's GMC.

Between consecutive frames: Shi-Tomasi corners on the downscaled grey previous frame, pyramidal
Lucas-Kanade flow to the current one, ``cv2.estimateAffinePartial2D`` with RANSAC on the surviving
pairs. The 2x3 affine (full-resolution pixels) maps previous-frame image points to current ones;
:func:`apply_affine_to_states` moves Kalman means/covariances with it.
"""

from __future__ import annotations

import cv2
import numpy as np

from uavloc.errors import InputError

__all__ = ["SparseFlowGMC", "apply_affine_to_states"]


class SparseFlowGMC:
    """Stateful estimator: :meth:`apply` takes each new frame and returns previous -> current affine."""

    def __init__(
        self,
        downscale: int = 2,
        max_corners: int = 1000,
        quality: float = 0.01,
        min_distance: float = 1.0,
        ransac_px: float = 3.0,
    ):
        self.downscale = max(1, int(downscale))
        self.max_corners, self.quality, self.min_distance = (
            int(max_corners),
            float(quality),
            float(min_distance),
        )
        self.ransac_px = float(ransac_px)
        self._prev: np.ndarray | None = None
        self._prev_pts: np.ndarray | None = None
        self.last_inliers = 0

    def reset(self) -> None:
        self._prev = self._prev_pts = None

    def _grey(self, image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.ndim == 3 and image.shape[2] == 3:
            g = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        elif image.ndim == 2:
            g = image
        else:
            raise InputError(
                f"camera-motion compensation needs an HxW or HxWx3 image, got shape {image.shape}"
            )
        if g.dtype != np.uint8:
            g = np.clip(g, 0, 255).astype(np.uint8)
        if self.downscale > 1:
            g = cv2.resize(
                g, (g.shape[1] // self.downscale, g.shape[0] // self.downscale), interpolation=cv2.INTER_AREA
            )
        return g

    def _corners(self, g: np.ndarray) -> np.ndarray | None:
        return cv2.goodFeaturesToTrack(
            g, maxCorners=self.max_corners, qualityLevel=self.quality, minDistance=self.min_distance,
            blockSize=3, useHarrisDetector=False, k=0.04,
        )  # fmt: skip

    def apply(self, image: np.ndarray) -> np.ndarray:
        """Affine ``(2, 3)`` from the previous frame to ``image`` (identity on the first frame or failure)."""
        g = self._grey(image)
        H = np.eye(2, 3)
        if (
            self._prev is None
            or self._prev.shape != g.shape
            or self._prev_pts is None
            or len(self._prev_pts) < 4
        ):
            self._prev, self._prev_pts = g, self._corners(g)
            self.last_inliers = 0
            return H
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(self._prev, g, self._prev_pts, None)
        ok = status.reshape(-1).astype(bool)
        src, dst = self._prev_pts.reshape(-1, 2)[ok], nxt.reshape(-1, 2)[ok]
        self.last_inliers = 0
        if len(src) >= 4:
            A, inliers = cv2.estimateAffinePartial2D(
                src, dst, method=cv2.RANSAC, ransacReprojThreshold=self.ransac_px
            )
            if A is not None:
                H = A.astype(np.float64)
                H[:, 2] *= self.downscale
                self.last_inliers = int(inliers.sum()) if inliers is not None else 0
        self._prev, self._prev_pts = g, self._corners(g)
        return H


def apply_affine_to_states(mean: np.ndarray, cov: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Warp ``(N, 8)`` XYWH-layout means and ``(N, 8, 8)`` covariances by a 2x3 affine.

    As BoT-SORT: the 2x2 part ``R`` acts on every (x, y)-like pair of the state (position, size,
    and their velocities), the translation on the centre only.
    """
    if len(mean) == 0:
        return mean, cov
    R, t = H[:, :2], H[:, 2]
    R8 = np.kron(np.eye(4), R)
    mean = mean @ R8.T
    mean[:, :2] += t
    cov = R8 @ cov @ R8.T
    return mean, cov
