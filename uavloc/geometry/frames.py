"""Frames of the aircraft and its cameras: ENU/NED world axes, FRD body, OpenCV camera, mounts, attitudes.

Names carry the direction: ``R_ab`` / ``T_ab`` map coordinates in frame ``b`` into frame ``a``
(``x_a = R_ab x_b + t_ab``), so ``t_wb`` is the body origin in the world and ``t_bc`` the camera
centre in the body (the lever arm). Frames:

* ``w``: the local ENU world (x east, y north, z up), see :class:`~uavloc.geometry.geodesy.LocalFrame`;
* ``n``: NED at the same origin (x north, y east, z down), the frame flight attitudes refer to;
* ``b``: aircraft body FRD (x forward, y right, z down);
* ``c``: OpenCV camera (x right, y down, z along the optical axis).

Attitude is (yaw, pitch, roll) applied intrinsically Z-Y-X to NED: ``R_nb = Rz(yaw) Ry(pitch) Rx(roll)``;
yaw is the heading from north towards east, pitch is positive nose up, roll positive right wing down.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array
from .rotations import euler_to_matrix, matrix_to_euler
from .se3 import compose, invert, make_pose, split_pose

__all__ = [
    "R_ENU_NED",
    "R_NED_ENU",
    "R_BC_FORWARD",
    "R_BC_NADIR",
    "enu_to_ned",
    "ned_to_enu",
    "gimbal_R_bc",
    "attitude_to_R_ned_body",
    "attitude_to_R_enu_body",
    "R_enu_body_to_attitude",
    "T_wb_from_attitude",
    "T_cw_from_T_wb",
    "T_wb_from_T_cw",
    "T_cw_from_attitude",
    "attitude_from_T_cw",
]

# NED <-> ENU axes swap (x<->y, z flipped); the matrix is its own inverse.
R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_NED_ENU = R_ENU_NED.copy()
# Camera looking along body x: x_c = y_b, y_c = z_b, z_c = x_b (columns: camera axes in the body).
R_BC_FORWARD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# Camera looking down body z with image x = body right, image y = body aft (image top = forward):
# the forward camera pitched by -90 deg.
R_BC_NADIR = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
for _const in (R_ENU_NED, R_NED_ENU, R_BC_FORWARD, R_BC_NADIR):
    _const.setflags(write=False)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """ENU vectors/points ``...x3`` -> NED ``...x3`` (same origin)."""
    v = as_float_array(v, "v", (3,))
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """NED vectors/points ``...x3`` -> ENU ``...x3`` (same origin)."""
    return enu_to_ned(v)


def _ypr(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    y, p, r = np.broadcast_arrays(
        as_float_array(yaw, "yaw"), as_float_array(pitch, "pitch"), as_float_array(roll, "roll")
    )
    return np.stack([y, p, r], axis=-1)


def gimbal_R_bc(yaw: np.ndarray = 0.0, pitch: np.ndarray = 0.0, roll: np.ndarray = 0.0) -> np.ndarray:
    """``R_bc`` of a camera on a gimbal: the forward camera turned by (yaw, pitch, roll) ZYX in the body.

    ``gimbal_R_bc(pitch=-pi/2)`` equals :data:`R_BC_NADIR` (looking straight down).
    """
    return euler_to_matrix(_ypr(yaw, pitch, roll), "ZYX") @ R_BC_FORWARD


def attitude_to_R_ned_body(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Flight attitude (radians, broadcast) -> ``R_nb`` ``...x3x3`` (body FRD to NED)."""
    return euler_to_matrix(_ypr(yaw, pitch, roll), "ZYX")


def attitude_to_R_enu_body(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Flight attitude (radians) -> ``R_wb`` ``...x3x3`` (body FRD to ENU)."""
    return R_ENU_NED @ attitude_to_R_ned_body(yaw, pitch, roll)


def R_enu_body_to_attitude(R_wb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``R_wb`` ``...x3x3`` -> (yaw, pitch, roll); pitch in ``[-pi/2, pi/2]``, roll 0 at gimbal lock."""
    R_wb = as_float_array(R_wb, "R_wb", (3, 3))
    ypr = matrix_to_euler(R_NED_ENU @ R_wb, "ZYX")
    return ypr[..., 0], ypr[..., 1], ypr[..., 2]


def T_wb_from_attitude(
    position_w: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray
) -> np.ndarray:
    """Body position in ENU ``...x3`` and attitude -> ``T_wb`` ``...x4x4`` (body to world)."""
    return make_pose(attitude_to_R_enu_body(yaw, pitch, roll), position_w)


def _T_bc(R_bc: np.ndarray, t_bc: np.ndarray | None) -> np.ndarray:
    return make_pose(as_float_array(R_bc, "R_bc", (3, 3)), np.zeros(3) if t_bc is None else t_bc)


def T_cw_from_T_wb(
    T_wb: np.ndarray, R_bc: np.ndarray = R_BC_FORWARD, t_bc: np.ndarray | None = None
) -> np.ndarray:
    """Body pose ``T_wb`` and mount (``R_bc``, lever arm ``t_bc`` in the body, m) -> camera ``T_cw``."""
    return invert(compose(T_wb, _T_bc(R_bc, t_bc)))


def T_wb_from_T_cw(
    T_cw: np.ndarray, R_bc: np.ndarray = R_BC_FORWARD, t_bc: np.ndarray | None = None
) -> np.ndarray:
    """Camera ``T_cw`` and mount (``R_bc``, ``t_bc``) -> body pose ``T_wb``; inverse of :func:`T_cw_from_T_wb`."""
    return compose(invert(T_cw), invert(_T_bc(R_bc, t_bc)))


def T_cw_from_attitude(
    position_w: np.ndarray,
    yaw: np.ndarray,
    pitch: np.ndarray,
    roll: np.ndarray,
    R_bc: np.ndarray = R_BC_FORWARD,
    t_bc: np.ndarray | None = None,
) -> np.ndarray:
    """Flight data (body position in ENU, attitude) and mount -> camera pose ``T_cw`` ``...x4x4``."""
    return T_cw_from_T_wb(T_wb_from_attitude(position_w, yaw, pitch, roll), R_bc, t_bc)


def attitude_from_T_cw(
    T_cw: np.ndarray, R_bc: np.ndarray = R_BC_FORWARD, t_bc: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Camera pose ``T_cw`` and mount -> (body position in ENU ``...x3``, yaw, pitch, roll)."""
    R_wb, t_wb = split_pose(T_wb_from_T_cw(T_cw, R_bc, t_bc))
    yaw, pitch, roll = R_enu_body_to_attitude(R_wb)
    return t_wb.copy(), yaw, pitch, roll
