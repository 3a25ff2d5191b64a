"""Camera pose in the runway frame -> aircraft pose (rigid mount) -> WGS84 + flight attitude.

The network gives the camera centre ``p`` and ``q`` = R_wc in the runway frame (ENU at point A). With
the calibrated mount ``T_bc`` (camera -> body FRD, lever arm in the body) the aircraft is
``T_rb = T_rc T_bc^-1`` (papers/004 Eqs. 5-9 run backwards). Attitudes are yaw/pitch/roll (ZYX) of
the body w.r.t. the local NED at the aircraft, as in the landing ``poses.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.geometry import (
    R_BC_FORWARD,
    R_ENU_NED,
    R_NED_ENU,
    euler_to_matrix,
    invert,
    make_pose,
    matrix_to_euler,
    quat_normalize,
    quat_to_matrix,
)
from uavloc.landing.runway import Runway


def T_rc_from_outputs(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """``[N,3]`` camera centres and ``[N,4]`` quaternions (w x y z, R_wc) -> ``[N,4,4]`` camera -> runway."""
    q = quat_normalize(np.asarray(quaternion, np.float64))
    return make_pose(quat_to_matrix(q), np.asarray(position, np.float64))


def aircraft_T_rb(T_rc: np.ndarray, T_bc: np.ndarray) -> np.ndarray:
    """Aircraft body -> runway frame from the camera pose and the mount (broadcast over ``N``)."""
    return T_rc @ invert(np.asarray(T_bc, np.float64))


def attitude_in_frame(R_rb: np.ndarray) -> np.ndarray:
    """``[N,3]`` (yaw, pitch, roll) rad of the body w.r.t. the NED aligned with the runway ENU frame."""
    return matrix_to_euler(R_NED_ENU @ R_rb, "ZYX")


@dataclass
class AircraftPose:
    """Per-frame WGS84 position (deg, deg, m ellipsoidal) and attitude w.r.t. the local NED (deg)."""

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    position_runway_m: np.ndarray  # [N,3] in the runway frame
    height_ft: np.ndarray  # above point A's level


def to_wgs84(runway: Runway, T_rx: np.ndarray) -> AircraftPose:
    """Poses ``[N,4,4]`` (body or camera -> runway frame) as WGS84 + local-NED attitude."""
    frame = runway.frame
    p = T_rx[:, :3, 3]
    lat, lon, alt = frame.from_enu(p)
    R_local = (
        np.swapaxes(frame.R_enu_enulocal(lat, lon), -1, -2) @ T_rx[:, :3, :3]
    )  # in the ENU at the aircraft
    ypr = np.degrees(matrix_to_euler(R_NED_ENU @ R_local, "ZYX"))
    return AircraftPose(
        np.degrees(lat), np.degrees(lon), alt, ypr[:, 0] % 360.0, ypr[:, 1], ypr[:, 2], p, p[:, 2] / 0.3048
    )


def camera_as_forward_body(T_rc: np.ndarray) -> np.ndarray:
    """Camera poses re-axed to a forward-looking FRD frame (x optical axis, y right, z down), so a level
    forward camera reads pitch = roll = 0 in `to_wgs84`."""
    out = np.array(T_rc, np.float64, copy=True)
    out[..., :3, :3] = T_rc[..., :3, :3] @ R_BC_FORWARD.T
    return out


def from_wgs84(
    runway: Runway, lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray,
    yaw_deg: np.ndarray, pitch_deg: np.ndarray, roll_deg: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Flight data (poses.csv columns) -> ``[N,4,4]`` body -> runway frame; inverse of `to_wgs84`."""
    frame = runway.frame
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    p = frame.to_enu(lat, lon, np.asarray(alt_m, np.float64))
    R_nb = euler_to_matrix(np.radians(np.stack([yaw_deg, pitch_deg, roll_deg], -1)), "ZYX")
    return make_pose(frame.R_enu_enulocal(lat, lon) @ R_ENU_NED @ R_nb, p)
