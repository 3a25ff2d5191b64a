"""The PiLoT/UAVD4L pose line ``name lon lat alt roll pitch yaw`` <-> camera pose ``T_cw`` in a map's ENU frame.

What the format means, checked against the public PiLoT code (github.com/Choyaa/PiLoT):

* ``pixloc/utils/transform.py`` (commit cf2952a), ``euler_angles_to_matrix_ECEF(euler, trans)`` with
  ``euler = [pitch, roll, yaw]`` (degrees) and ``trans = [lon, lat, alt]``::

      rot_pose_in_enu = Rotation.from_euler('xyz', [pitch, roll, yaw], degrees=True).as_matrix()
      R_c2w = get_rotation_enu_in_ecef(lon, lat) @ rot_pose_in_enu     # columns east, north, up
      t_c2w = WGS84_to_ECEF([lon, lat, alt])                          # pyproj EPSG:4326 -> geocent

* ``main.py`` ``load_poses`` (seen in ``.history/main_20251223192400.py``, commit 98d5d4e; the later
  pose-I/O helper ``load_pose_dict`` does the same) reads ``lon lat alt roll pitch yaw``, builds
  ``euler = [pitch, roll, yaw]``, calls the function above and then negates columns 1 and 2 of
  ``R_c2w`` ("Y axis flipped, 2-D origin top-left; Z axis flipped") to get the OpenCV camera it
  localises with; its results are written back as ``name lon lat alt roll pitch yaw``. So the Euler
  angles describe an OpenGL/OSG camera (x right, y up, z backwards), and OpenCV's camera is that one
  with y and z flipped.

Hence, with scipy's lower-case (extrinsic) ``'xyz'``::

    R_enu_cam_gl = Rz(yaw) @ Ry(roll) @ Rx(pitch)        R_enu_cam_cv = R_enu_cam_gl @ diag(1, -1, -1)

where ENU is the local tangent frame *at the camera's own (lon, lat)* and ``alt`` is the WGS84
ellipsoidal height in metres (pyproj's geographic-to-geocentric transform takes it as such).
Consequences (tested): all zeros = nadir camera, image right = east, image top = north; ``pitch``
is the tilt away from nadir (90 = looking at the horizon), so ``pitch = 90 - depression`` for a
level camera; ``yaw`` turns the camera counter-clockwise seen from above (90 = looking west at
``pitch = 90``), so ``yaw = -heading`` for a compass heading; ``roll`` (rotation about north
before yaw) is the small residual. Readers and writers here use exactly this; nothing else in
the project uses these angles (inside, poses are ``T_cw`` in the map's ENU frame).
"""

from __future__ import annotations

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import (
    LocalFrame,
    euler_to_matrix,
    invert,
    make_pose,
    matrix_to_euler,
    split_pose,
)

__all__ = [
    "R_GL_CV",
    "pilot_euler_to_R_enu_cam",
    "R_enu_cam_to_pilot_euler",
    "pilot_pose_to_T_cw",
    "T_cw_to_pilot_pose",
    "pose_line",
]

# OpenCV camera axes expressed in the OpenGL/OSG camera (y and z flipped); its own inverse.
R_GL_CV = np.diag([1.0, -1.0, -1.0])
R_GL_CV.setflags(write=False)


def pilot_euler_to_R_enu_cam(roll_deg: np.ndarray, pitch_deg: np.ndarray, yaw_deg: np.ndarray) -> np.ndarray:
    """PiLoT (roll, pitch, yaw) in degrees (broadcast) -> ``R`` ``...x3x3``: OpenCV camera to the local ENU."""
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll_deg, float), np.asarray(pitch_deg, float), np.asarray(yaw_deg, float)
    )
    angles = np.radians(np.stack([pitch, roll, yaw], axis=-1))
    return euler_to_matrix(angles, "xyz") @ R_GL_CV


def R_enu_cam_to_pilot_euler(R_enu_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`pilot_euler_to_R_enu_cam` -> (roll, pitch, yaw) degrees; roll in [-90, 90]."""
    ang = np.degrees(matrix_to_euler(np.asarray(R_enu_cam, float) @ R_GL_CV, "xyz"))
    return ang[..., 1], ang[..., 0], ang[..., 2]


def pilot_pose_to_T_cw(
    frame: LocalFrame,
    lon_deg: np.ndarray,
    lat_deg: np.ndarray,
    alt_m: np.ndarray,
    roll_deg: np.ndarray,
    pitch_deg: np.ndarray,
    yaw_deg: np.ndarray,
) -> np.ndarray:
    """Pose-file values (``...``) -> ``T_cw`` ``...x4x4`` in ``frame``'s ENU (OpenCV camera)."""
    lon, lat, alt = (np.asarray(v, float) for v in (lon_deg, lat_deg, alt_m))
    values = np.stack(np.broadcast_arrays(lon, lat, alt, roll_deg, pitch_deg, yaw_deg))
    if not np.all(np.isfinite(values)):
        raise InputError("pose has NaN or inf in lon lat alt roll pitch yaw; fix the pose line")
    if np.any(np.abs(lat) > 90):
        raise InputError(
            f"latitude {np.max(np.abs(lat)):.6g} deg is outside [-90, 90]; are lon and lat swapped?"
        )
    position = frame.to_enu_deg(lat, lon, alt)
    R_local_cam = pilot_euler_to_R_enu_cam(roll_deg, pitch_deg, yaw_deg)
    R_w_cam = frame.R_enu_enulocal(np.radians(lat), np.radians(lon)) @ R_local_cam
    return invert(make_pose(R_w_cam, position))


def T_cw_to_pilot_pose(
    frame: LocalFrame, T_cw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``T_cw`` ``...x4x4`` in ``frame``'s ENU -> (lon, lat, alt, roll, pitch, yaw): degrees, metres, degrees."""
    R_w_cam, position = split_pose(invert(T_cw))
    lat_deg, lon_deg, alt = frame.from_enu_deg(position)
    R_local_w = np.swapaxes(frame.R_enu_enulocal(np.radians(lat_deg), np.radians(lon_deg)), -1, -2)
    roll, pitch, yaw = R_enu_cam_to_pilot_euler(R_local_w @ R_w_cam)
    return lon_deg, lat_deg, alt, roll, pitch, yaw


def pose_line(name: str, frame: LocalFrame, T_cw: np.ndarray) -> str:
    """``name lon lat alt roll pitch yaw`` with fixed decimals (1e-10 deg ~ 0.01 mm, 1e-6 deg)."""
    lon, lat, alt, roll, pitch, yaw = (float(v) for v in T_cw_to_pilot_pose(frame, T_cw))
    return f"{name} {lon:.10f} {lat:.10f} {alt:.4f} {roll:.6f} {pitch:.6f} {yaw:.6f}"
