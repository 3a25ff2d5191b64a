"""PTZ commands from a world point and the fixed cameras' boxes (papers/001 section 3.7).

The PTZ base frame: x along pan 0 / tilt 0, y to the left, z up (right-handed); ``R_bw`` rotates world
vectors into it. For the direction ``v = R_bw (X - C)`` to the target:

``azimuth = atan2(v_y, v_x)``, ``elevation = atan(v_z / sqrt(v_x^2 + v_y^2))``, ``distance = |v|``.

Zoom: the target's size is taken inversely proportional to distance, so camera j (distance ``d_j`` to
the target, box ``w_j x h_j`` in a ``W_j x H_j`` frame) asks for the scale
``S_j = (|v| / d_j) * min(W_j / w_j, H_j / h_j)`` and the command is ``S = UF * min_j S_j`` with the
undershoot factor ``0 < UF < 1``, clipped to the zoom limits. ``focal_ratio_j = f_ptz(zoom 0) / f_j``
generalises the paper's formula to a PTZ whose wide focal length differs from the fixed cameras'
(1 = the paper, which had similar fields of view).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uavloc.errors import InputError

__all__ = ["PTZMount", "PTZCommand", "azimuth_elevation_distance", "zoom_scale", "command_for_target"]


@dataclass(frozen=True)
class PTZMount:
    """Where the PTZ sits: ``position`` (world, m) and ``R_bw`` (world -> PTZ base frame)."""

    position: np.ndarray
    R_bw: np.ndarray

    @staticmethod
    def facing(position, yaw_rad: float) -> PTZMount:
        """A level mount in an ENU-like world (z up) whose pan 0 points at heading ``yaw_rad`` (from +x)."""
        c, s = np.cos(yaw_rad), np.sin(yaw_rad)
        R_wb = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return PTZMount(np.asarray(position, dtype=np.float64), R_wb.T)


@dataclass(frozen=True)
class PTZCommand:
    pan_rad: float
    tilt_rad: float
    distance_m: float
    zoom_scale: float
    timestamp_s: float = 0.0
    zoom_value: float | None = None  # the camera's own zoom command, when a PTZZoomModel is given


def azimuth_elevation_distance(mount: PTZMount, X_w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Azimuth, elevation (rad) and distance (m) of world points ``(N, 3)`` (or one point) from the PTZ."""
    X = np.asarray(X_w, dtype=np.float64)
    v = (X - mount.position) @ np.asarray(mount.R_bw).T
    az = np.arctan2(v[..., 1], v[..., 0])
    el = np.arctan2(v[..., 2], np.hypot(v[..., 0], v[..., 1]))  # = atan(z / sqrt(x^2 + y^2)), safe at 0
    return az, el, np.linalg.norm(v, axis=-1)


def zoom_scale(
    ptz_distance_m: float,
    camera_distances_m: Sequence[float],
    boxes_wh: Sequence[tuple[float, float]],
    frame_sizes: Sequence[tuple[int, int]],
    undershoot: float = 0.4,
    focal_ratios: Sequence[float] | None = None,
    limits: tuple[float, float] = (1.0, 30.0),
) -> float:
    """``UF * min_j S_j`` clipped to ``limits`` (paper Eq. for S_j); boxes and frames in pixels."""
    if not 0.0 < undershoot <= 1.0:
        raise InputError(f"undershoot={undershoot}: the undershoot factor must lie in (0, 1]")
    if not len(boxes_wh):
        raise InputError("zoom_scale needs the target's box in at least one fixed camera")
    ratios = np.ones(len(boxes_wh)) if focal_ratios is None else np.asarray(focal_ratios, dtype=np.float64)
    s = []
    for d, (w, h), (W, H), r in zip(camera_distances_m, boxes_wh, frame_sizes, ratios):
        if w <= 0 or h <= 0 or d <= 0:
            continue
        s.append(ptz_distance_m / d * min(W / w, H / h) / r)
    if not s:
        return float(limits[0])
    return float(np.clip(undershoot * min(s), *limits))


def command_for_target(
    mount: PTZMount,
    X_w: np.ndarray,
    camera_centres: Sequence[np.ndarray],
    boxes_wh: Sequence[tuple[float, float]],
    frame_sizes: Sequence[tuple[int, int]],
    undershoot: float = 0.4,
    focal_ratios: Sequence[float] | None = None,
    limits: tuple[float, float] = (1.0, 30.0),
    timestamp_s: float = 0.0,
    zoom_model=None,
) -> PTZCommand:
    """Pan/tilt/zoom for a triangulated point and its boxes in the fixed cameras.

    ``zoom_model`` (:class:`uavloc.ptz.zoom_control.PTZZoomModel`) adds the camera's zoom command for
    the scale and corrects pan/tilt for the principal point at that zoom.
    """
    az, el, dist = azimuth_elevation_distance(mount, X_w)
    d_cams = [float(np.linalg.norm(np.asarray(X_w) - np.asarray(c))) for c in camera_centres]
    s = zoom_scale(float(dist), d_cams, boxes_wh, frame_sizes, undershoot, focal_ratios, limits)
    zoom = None
    if zoom_model is not None:
        zoom = zoom_model.zoom_for_scale(s)
        d_pan, d_tilt = zoom_model.pointing_correction(zoom)
        az, el = az + d_pan, el + d_tilt
    return PTZCommand(float(az), float(el), float(dist), s, timestamp_s, zoom)
