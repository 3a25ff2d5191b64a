"""Differentiable SE(3) in torch; the twin of ``uavloc.geometry.se3`` (same names and conventions).

Twists are ``xi = [w, v]`` (rotation first), updates left-multiplied ``T <- se3_exp(delta) @ T``,
poses ``...x4x4`` named by direction (``T_cw`` maps world to camera).
"""

from __future__ import annotations

import torch
from torch import Tensor

from .so3 import _check, poly, series_threshold, sinc_coeffs, skew, so3_exp, so3_log

__all__ = [
    "make_pose",
    "split_pose",
    "se3_exp",
    "se3_log",
    "compose",
    "invert",
    "transform_points",
    "adjoint",
    "pose_jacobian_left",
]

_C_SERIES = (1 / 6, -1 / 120, 1 / 5040, -1 / 362880, 1 / 39916800, -1 / 6227020800)  # (t - sin t)/t^3
# (1 - (t/2) cot(t/2)) / t^2 = sum_{n>=1} -(-1)^n B_2n x^(n-1) / (2n)!
_D_SERIES = (1 / 12, 1 / 720, 1 / 30240, 1 / 1209600, 1 / 47900160, 691 / 1307674368000, 1 / 74724249600)


def make_pose(R: Tensor, t: Tensor) -> Tensor:
    """Rotation ``...x3x3`` and translation ``...x3`` (broadcast) -> ``...x4x4``."""
    _check(R, "R", (3, 3))
    _check(t, "t", (3,))
    batch = torch.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    top = torch.cat([R.expand(batch + (3, 3)), t.expand(batch + (3,))[..., None]], dim=-1)
    bottom = torch.zeros(batch + (1, 4), dtype=R.dtype, device=R.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def split_pose(T: Tensor) -> tuple[Tensor, Tensor]:
    """``...x4x4`` -> (``R ...x3x3``, ``t ...x3``)."""
    _check(T, "T", (4, 4))
    return T[..., :3, :3], T[..., :3, 3]


def _c_coeff(theta2: Tensor) -> Tensor:
    small = theta2 < series_threshold(theta2.dtype, 0.1)
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = torch.sqrt(t2)
    return torch.where(small, poly(theta2, _C_SERIES), (t - torch.sin(t)) / (t2 * t))


def _d_coeff(theta2: Tensor) -> Tensor:
    small = theta2 < series_threshold(theta2.dtype, 0.3)
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    h = 0.5 * torch.sqrt(t2)
    return torch.where(small, poly(theta2, _D_SERIES), (1.0 - h * torch.cos(h) / torch.sin(h)) / t2)


def se3_exp(xi: Tensor) -> Tensor:
    """Twist ``...x6`` = ``[w, v]`` -> ``...x4x4`` (``t = V(w) v``)."""
    _check(xi, "xi", (6,))
    w, v = xi[..., :3], xi[..., 3:]
    theta2 = (w * w).sum(-1)
    _, b = sinc_coeffs(theta2)
    k = skew(w)
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device)
    V = eye + b[..., None, None] * k + _c_coeff(theta2)[..., None, None] * (k @ k)
    return make_pose(so3_exp(w), (V @ v[..., None])[..., 0])


def se3_log(T: Tensor) -> Tensor:
    """``...x4x4`` -> twist ``...x6`` = ``[w, v]``, ``|w|`` in ``[0, pi]``."""
    R, t = split_pose(T)
    w = so3_log(R)
    theta2 = (w * w).sum(-1)
    k = skew(w)
    eye = torch.eye(3, dtype=T.dtype, device=T.device)
    V_inv = eye - 0.5 * k + _d_coeff(theta2)[..., None, None] * (k @ k)
    return torch.cat([w, (V_inv @ t[..., None])[..., 0]], dim=-1)


def compose(T_ab: Tensor, T_bc: Tensor) -> Tensor:
    """``T_ac = T_ab @ T_bc`` (broadcasts)."""
    return _check(T_ab, "T_ab", (4, 4)) @ _check(T_bc, "T_bc", (4, 4))


def invert(T_ab: Tensor) -> Tensor:
    """``T_ba`` from ``T_ab`` using ``R^T``."""
    R, t = split_pose(T_ab)
    Rt = R.transpose(-1, -2)
    return make_pose(Rt, -(Rt @ t[..., None])[..., 0])


def transform_points(T_ab: Tensor, X_b: Tensor) -> Tensor:
    """Apply ``T_ab`` ``...x4x4`` to points ``...xNx3`` (batch dims broadcast) or a single ``3``."""
    R, t = split_pose(T_ab)
    _check(X_b, "X_b", (3,))
    if X_b.ndim == 1:
        return (R @ X_b[:, None])[..., 0] + t
    return X_b @ R.transpose(-1, -2) + t[..., None, :]


def adjoint(T_ab: Tensor) -> Tensor:
    """``...x6x6`` adjoint for ``[w, v]`` twists: ``T exp(xi) T^-1 = exp(adjoint(T) xi)``."""
    R, t = split_pose(T_ab)
    zero = torch.zeros_like(R)
    top = torch.cat([R, zero], dim=-1)
    bottom = torch.cat([skew(t) @ R, R], dim=-1)
    return torch.cat([top, bottom], dim=-2)


def pose_jacobian_left(points_c: Tensor) -> Tensor:
    """``d(exp(delta) p)/d delta`` at 0 for camera-frame points ``...x3`` -> ``...x3x6`` = ``[-[p]x | I]``."""
    _check(points_c, "points_c", (3,))
    eye = torch.eye(3, dtype=points_c.dtype, device=points_c.device).expand(points_c.shape[:-1] + (3, 3))
    return torch.cat([-skew(points_c), eye], dim=-1)
