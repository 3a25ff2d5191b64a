"""Geometry of the runtime (numpy only): rotations, SE(3), the OpenCV pinhole camera, WGS84 geodesy, frames.

Conventions are those of DESIGN.md: radians and metres, ``T_cw`` maps world to camera, twists are
``[w, v]`` with left-multiplied updates ``T <- se3_exp(delta) @ T``, quaternions ``(w, x, y, z)``
Hamilton with ``w >= 0``, Euler ``'ZYX'`` (yaw, pitch, roll) unless named otherwise.
"""

from .camera import PinholeCamera
from .frames import (
    R_BC_FORWARD,
    R_BC_NADIR,
    R_ENU_NED,
    R_NED_ENU,
    R_enu_body_to_attitude,
    T_cw_from_attitude,
    T_cw_from_T_wb,
    T_wb_from_attitude,
    T_wb_from_T_cw,
    attitude_from_T_cw,
    attitude_to_R_enu_body,
    attitude_to_R_ned_body,
    enu_to_ned,
    gimbal_R_bc,
    ned_to_enu,
)
from .geodesy import (
    WGS84_A,
    WGS84_B,
    WGS84_E2,
    WGS84_F,
    LocalFrame,
    ecef_to_enu,
    ecef_to_geodetic,
    enu_to_ecef,
    enu_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_enu,
    rotation_enu_ecef,
)
from .rotations import (
    axis_angle_to_matrix,
    euler_to_matrix,
    euler_to_quat,
    matrix_to_axis_angle,
    matrix_to_euler,
    matrix_to_quat,
    quat_canonical,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    quat_to_euler,
    quat_to_matrix,
    quat_to_rotvec,
    rotvec_to_quat,
    skew,
    so3_exp,
    so3_log,
)
from .se3 import (
    adjoint,
    compose,
    invert,
    make_pose,
    pose_jacobian_left,
    se3_exp,
    se3_log,
    split_pose,
    transform_points,
)

__all__ = [
    # rotations
    "skew", "so3_exp", "so3_log", "quat_multiply", "quat_conjugate", "quat_normalize", "quat_canonical",
    "quat_to_matrix", "matrix_to_quat", "quat_to_rotvec", "rotvec_to_quat", "axis_angle_to_matrix",
    "matrix_to_axis_angle", "euler_to_matrix", "matrix_to_euler", "euler_to_quat", "quat_to_euler",
    # se3
    "make_pose", "split_pose", "se3_exp", "se3_log", "compose", "invert", "transform_points", "adjoint",
    "pose_jacobian_left",
    # camera
    "PinholeCamera",
    # geodesy
    "WGS84_A", "WGS84_F", "WGS84_B", "WGS84_E2", "geodetic_to_ecef", "ecef_to_geodetic", "rotation_enu_ecef",
    "ecef_to_enu", "enu_to_ecef", "geodetic_to_enu", "enu_to_geodetic", "LocalFrame",
    # frames
    "R_ENU_NED", "R_NED_ENU", "R_BC_FORWARD", "R_BC_NADIR", "enu_to_ned", "ned_to_enu", "gimbal_R_bc",
    "attitude_to_R_ned_body", "attitude_to_R_enu_body", "R_enu_body_to_attitude", "T_wb_from_attitude",
    "T_cw_from_T_wb", "T_wb_from_T_cw", "T_cw_from_attitude", "attitude_from_T_cw",
]  # fmt: skip
