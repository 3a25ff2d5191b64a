"""Cameras for stereo localisation (numpy + OpenCV): checkerboard calibration with outlier-view
dropping, a synthetic checkerboard renderer, undistortion, PTZ zoom-intrinsics fits, and midpoint /
DLT triangulation with their 2D and 3D errors (papers/001 sections 2.5-2.6, 3.5-3.6).
"""

from .calibration import CalibrationResult, StereoResult, calibrate_intrinsics, calibrate_stereo, find_corners
from .checkerboard import Checkerboard, render_checkerboard
from .rig import CalibratedCamera, undistort_pixels
from .triangulation import (
    Rays,
    associate_and_triangulate,
    error_3d,
    midpoint_n,
    midpoint_two,
    pixel_rays,
    reprojection_errors,
    triangulate_dlt,
    triangulate_dlt_n,
)
from .zoom import ZoomFit, fit_zoom_curve

__all__ = [
    "CalibratedCamera", "CalibrationResult", "Checkerboard", "Rays", "StereoResult", "ZoomFit",
    "associate_and_triangulate", "calibrate_intrinsics", "calibrate_stereo", "error_3d", "find_corners",
    "fit_zoom_curve", "midpoint_n", "midpoint_two", "pixel_rays", "render_checkerboard", "reprojection_errors",
    "triangulate_dlt", "triangulate_dlt_n", "undistort_pixels",
]  # fmt: skip
