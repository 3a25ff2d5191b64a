"""Checkerboard calibration with OpenCV: intrinsics per camera, then stereo extrinsics with the
intrinsics fixed (papers/001 section 3.5). Views are dropped worst-first until the mean reprojection
error is at or below a target (the paper: "around 1 pixel or less"), as MATLAB's calibrator is used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import PinholeCamera
from uavloc.stereo.checkerboard import Checkerboard

__all__ = ["find_corners", "CalibrationResult", "StereoResult", "calibrate_intrinsics", "calibrate_stereo"]

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)


def find_corners(image: np.ndarray, board: Checkerboard, refine_window: int = 5) -> np.ndarray | None:
    """Sub-pixel inner corners ``(rows*cols, 2)`` of a grey or RGB image, or None when the board is not found."""
    g = np.asarray(image)
    if g.ndim == 3:
        g = cv2.cvtColor(g, cv2.COLOR_RGB2GRAY)
    if g.dtype != np.uint8:
        raise InputError(f"find_corners: expected a uint8 image, got {g.dtype}")
    ok, corners = cv2.findChessboardCorners(
        g, (board.cols, board.rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not ok:
        return None
    corners = cv2.cornerSubPix(g, corners, (refine_window, refine_window), (-1, -1), _SUBPIX)
    return corners.reshape(-1, 2).astype(np.float64)


def _view_errors(obj, img, rvecs, tvecs, K, dist) -> np.ndarray:
    """Mean reprojection error (pixels) of every view."""
    out = []
    for o, p, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        out.append(float(np.linalg.norm(proj.reshape(-1, 2) - p.reshape(-1, 2), axis=1).mean()))
    return np.array(out)


@dataclass(frozen=True)
class CalibrationResult:
    """Intrinsics, per-view poses ``T_cb`` and errors; ``kept`` indexes the input views used."""

    camera: PinholeCamera
    rms: float  # OpenCV's RMS reprojection error of the final fit
    mean_error: float  # mean over kept views of their mean corner error (MATLAB's "overall mean error")
    view_errors: np.ndarray
    kept: np.ndarray
    dropped: np.ndarray
    T_cb: np.ndarray = field(repr=False)


def calibrate_intrinsics(
    image_points: Sequence[np.ndarray | None],
    board: Checkerboard,
    image_size: tuple[int, int],
    target_mean_error: float = 1.0,
    min_views: int = 6,
    flags: int = 0,
) -> CalibrationResult:
    """``cv2.calibrateCamera`` on the views with corners, dropping the worst view while the mean
    reprojection error exceeds ``target_mean_error`` and more than ``min_views`` remain.

    ``image_points[i]`` is ``find_corners`` output (None for a view without a board). ``image_size``
    is ``(width, height)``.
    """
    idx = np.array([i for i, p in enumerate(image_points) if p is not None], dtype=int)
    if len(idx) < 3:
        raise InputError(f"calibration needs at least 3 views with a detected board, got {len(idx)}")
    objp = board.object_points().astype(np.float32)
    dropped: list[int] = []
    while True:
        obj = [objp] * len(idx)
        img = [np.asarray(image_points[i], dtype=np.float32).reshape(-1, 1, 2) for i in idx]
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, tuple(image_size), None, None, flags=flags)
        errs = _view_errors(obj, img, rvecs, tvecs, K, dist)
        if errs.mean() <= target_mean_error or len(idx) <= min_views:
            break
        worst = int(np.argmax(errs))
        dropped.append(int(idx[worst]))
        idx = np.delete(idx, worst)
    T = np.zeros((len(idx), 4, 4))
    for k, (r, t) in enumerate(zip(rvecs, tvecs)):
        T[k, :3, :3] = cv2.Rodrigues(r)[0]
        T[k, :3, 3] = t.ravel()
        T[k, 3, 3] = 1.0
    cam = PinholeCamera.from_K(K, image_size[0], image_size[1], dist.ravel()[:5])
    return CalibrationResult(cam, float(rms), float(errs.mean()), errs, idx, np.array(dropped, int), T)


@dataclass(frozen=True)
class StereoResult:
    """``T_21`` maps camera-1 coordinates to camera-2 (``x2 = R x1 + t``), errors per kept pair."""

    T_21: np.ndarray
    rms: float
    mean_error: float
    pair_errors: np.ndarray
    kept: np.ndarray
    dropped: np.ndarray
    E: np.ndarray = field(repr=False)
    F: np.ndarray = field(repr=False)


def calibrate_stereo(
    points_1: Sequence[np.ndarray | None],
    points_2: Sequence[np.ndarray | None],
    camera_1: PinholeCamera,
    camera_2: PinholeCamera,
    board: Checkerboard,
    target_mean_error: float = 1.0,
    min_pairs: int = 3,
) -> StereoResult:
    """``cv2.stereoCalibrate`` with ``CALIB_FIX_INTRINSIC`` (intrinsics from :func:`calibrate_intrinsics`),
    dropping the worst pair while the mean error is above ``target_mean_error``."""
    idx = np.array(
        [i for i, (a, b) in enumerate(zip(points_1, points_2)) if a is not None and b is not None], int
    )
    if len(idx) < 1:
        raise InputError("stereo calibration needs at least one view pair where both cameras see the board")
    objp = board.object_points().astype(np.float32)
    K1, d1, K2, d2 = camera_1.K, np.asarray(camera_1.dist), camera_2.K, np.asarray(camera_2.dist)
    size = (camera_1.width, camera_1.height)
    dropped: list[int] = []
    while True:
        obj = [objp] * len(idx)
        p1 = [np.asarray(points_1[i], np.float32).reshape(-1, 1, 2) for i in idx]
        p2 = [np.asarray(points_2[i], np.float32).reshape(-1, 1, 2) for i in idx]
        rms, _, _, _, _, R, T, E, F = cv2.stereoCalibrate(
            obj, p1, p2, K1, d1, K2, d2, size, flags=cv2.CALIB_FIX_INTRINSIC,
            criteria=(cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-7),
        )  # fmt: skip
        errs = _pair_errors(obj, p1, p2, K1, d1, K2, d2, R, T)
        if errs.mean() <= target_mean_error or len(idx) <= min_pairs:
            break
        worst = int(np.argmax(errs))
        dropped.append(int(idx[worst]))
        idx = np.delete(idx, worst)
    T21 = np.eye(4)
    T21[:3, :3], T21[:3, 3] = R, T.ravel()
    return StereoResult(T21, float(rms), float(errs.mean()), errs, idx, np.array(dropped, int), E, F)


def _pair_errors(obj, p1, p2, K1, d1, K2, d2, R, T) -> np.ndarray:
    """Per pair: board pose from camera 1 (solvePnP), chained to camera 2 by (R, T); mean error of both."""
    out = []
    for o, a, b in zip(obj, p1, p2):
        _, r1, t1 = cv2.solvePnP(o, a, K1, d1)
        R1 = cv2.Rodrigues(r1)[0]
        r2 = cv2.Rodrigues(R @ R1)[0]
        t2 = R @ t1 + T.reshape(3, 1)
        e1 = np.linalg.norm(cv2.projectPoints(o, r1, t1, K1, d1)[0].reshape(-1, 2) - a.reshape(-1, 2), axis=1)
        e2 = np.linalg.norm(cv2.projectPoints(o, r2, t2, K2, d2)[0].reshape(-1, 2) - b.reshape(-1, 2), axis=1)
        out.append(float(np.concatenate([e1, e2]).mean()))
    return np.array(out)
