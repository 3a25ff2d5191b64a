"""Differentiable geometry in torch for training: the twins of ``uavloc.geometry`` (same conventions).

SO(3)/SE(3) with ``[w, v]`` twists and left-multiplied updates, quaternions ``(w, x, y, z)``, and
OpenCV pinhole projection with distortion and analytic Jacobians. No Lightning, no datasets.
"""

from .camera import camera_tensors, distort, distort_jacobian, project, project_jacobian, undistort, unproject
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
from .so3 import (
    matrix_to_quat,
    quat_canonical,
    quat_multiply,
    quat_to_matrix,
    quat_to_rotvec,
    rotvec_to_quat,
    skew,
    so3_exp,
    so3_log,
)

__all__ = [
    "skew", "so3_exp", "so3_log", "quat_multiply", "quat_canonical", "quat_to_matrix", "matrix_to_quat",
    "quat_to_rotvec", "rotvec_to_quat",
    "make_pose", "split_pose", "se3_exp", "se3_log", "compose", "invert", "transform_points", "adjoint",
    "pose_jacobian_left",
    "camera_tensors", "distort", "distort_jacobian", "undistort", "project", "project_jacobian", "unproject",
]  # fmt: skip
