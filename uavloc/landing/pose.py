"""Camera pose in the runway frame -> aircraft pose (rigid mount) -> WGS84 + flight attitude.

The network gives the camera centre ``p`` and ``q`` = R_wc in the runway frame (ENU at point A). With
the calibrated mount ``T_bc`` (camera -> body FRD, lever arm in the body) the aircraft is
``T_rb = T_rc T_bc^-1`` (papers/004 Eqs. 5-9 run backwards). Attitudes are yaw/pitch/roll (ZYX) of
the body w.r.t. the local NED at the aircraft, as in the landing ``poses.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.geometry import R_NED_ENU, invert, make_pose, matrix_to_euler, quat_normalize, quat_to_matrix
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
    R_local = np.swapaxes(frame.R_enu_enulocal(lat, lon), -1, -2) @ T_rx[:, :3, :3]  # in the ENU at the aircraft
    ypr = np.degrees(matrix_to_euler(R_NED_ENU @ R_local, "ZYX"))
    return AircraftPose(
        np.degrees(lat), np.degrees(lon), alt, ypr[:, 0] % 360.0, ypr[:, 1], ypr[:, 2], p, p[:, 2] / 0.3048
    )
