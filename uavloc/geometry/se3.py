"""Rigid transforms in numpy: SE(3) exp/log, compose, invert, apply, and the left-perturbation Jacobian.

Poses are ``...x4x4`` homogeneous matrices named by direction: ``T_cw`` maps world to camera,
``x_c = R_cw x_w + t_cw``. Twists are ``xi = [w, v]`` (rotation first, then translation, ``...x6``)
and updates are left-multiplied, ``T <- se3_exp(delta) @ T``, so ``delta`` lives in the frame ``T``
maps into (the camera frame for ``T_cw``).
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array
from .rotations import _sinc_coeffs, skew, so3_exp, so3_log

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

# (t - sin t)/t^3 and (1 - (t/2) cot(t/2))/t^2 cancel for small t: below these theta^2 their power
# series in theta^2 is used; each side of the switch is accurate to ~1e-14 relative (checked with mpmath).
_C_SERIES_THETA2 = 0.1
_D_SERIES_THETA2 = 0.3
# C = sum_n (-x)^n / (2n+3)!
_C_SERIES = (1 / 6, -1 / 120, 1 / 5040, -1 / 362880, 1 / 39916800, -1 / 6227020800)
# D = sum_{n>=1} -(-1)^n B_2n x^(n-1) / (2n)!, B_2n the Bernoulli numbers
_D_SERIES = (1 / 12, 1 / 720, 1 / 30240, 1 / 1209600, 1 / 47900160, 691 / 1307674368000, 1 / 74724249600)


def _poly(x: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    """Horner evaluation of ``sum_i coeffs[i] * x**i``."""
    out = np.full_like(x, coeffs[-1])
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotation ``...x3x3`` and translation ``...x3`` (broadcast) -> homogeneous ``...x4x4``."""
    R = as_float_array(R, "R", (3, 3))
    t = as_float_array(t, "t", (3,))
    batch = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def split_pose(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``...x4x4`` -> (``R ...x3x3``, ``t ...x3``) views."""
    T = as_float_array(T, "T", (4, 4))
    return T[..., :3, :3], T[..., :3, 3]


def _c_coeff(theta2: np.ndarray) -> np.ndarray:
    """``C = (t - sin t) / t^3``."""
    small = theta2 < _C_SERIES_THETA2
    t2 = np.where(small, 1.0, theta2)
    t = np.sqrt(t2)
    big = (t - np.sin(t)) / (t2 * t)
    return np.where(small, _poly(theta2, _C_SERIES), big)


def _d_coeff(theta2: np.ndarray) -> np.ndarray:
    """``D = (1 - (t/2) cot(t/2)) / t^2``, the ``[w]x^2`` coefficient of ``V^-1`` (finite up to pi)."""
    small = theta2 < _D_SERIES_THETA2
    t2 = np.where(small, 1.0, theta2)
    h = 0.5 * np.sqrt(t2)
    big = (1.0 - h * np.cos(h) / np.sin(h)) / t2
    return np.where(small, _poly(theta2, _D_SERIES), big)


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """Twist ``...x6`` = ``[w, v]`` -> ``...x4x4``: ``R = exp([w]x)``, ``t = V(w) v`` (true SE(3) exp)."""
    xi = as_float_array(xi, "xi", (6,))
    w, v = xi[..., :3], xi[..., 3:]
    theta2 = np.sum(w * w, axis=-1)
    _, b = _sinc_coeffs(theta2)
    c = _c_coeff(theta2)
    k = skew(w)
    V = np.eye(3) + b[..., None, None] * k + c[..., None, None] * (k @ k)
    return make_pose(so3_exp(w), np.einsum("...ij,...j->...i", V, v))


def se3_log(T: np.ndarray) -> np.ndarray:
    """``...x4x4`` -> twist ``...x6`` = ``[w, v]`` with ``|w|`` in ``[0, pi]``; inverse of :func:`se3_exp`."""
    R, t = split_pose(T)
    w = so3_log(R)
    theta2 = np.sum(w * w, axis=-1)
    k = skew(w)
    V_inv = np.eye(3) - 0.5 * k + _d_coeff(theta2)[..., None, None] * (k @ k)
    return np.concatenate([w, np.einsum("...ij,...j->...i", V_inv, t)], axis=-1)


def compose(T_ab: np.ndarray, T_bc: np.ndarray) -> np.ndarray:
    """``T_ac = T_ab @ T_bc`` for ``...x4x4`` poses (broadcasts)."""
    return as_float_array(T_ab, "T_ab", (4, 4)) @ as_float_array(T_bc, "T_bc", (4, 4))


def invert(T_ab: np.ndarray) -> np.ndarray:
    """``T_ba = T_ab^-1`` using ``R^T`` (exact for rigid transforms, no general inverse)."""
    R, t = split_pose(T_ab)
    Rt = np.swapaxes(R, -1, -2)
    return make_pose(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def transform_points(T_ab: np.ndarray, X_b: np.ndarray) -> np.ndarray:
    """Apply ``T_ab`` (``...x4x4``) to points ``X_b``: ``x_a = R x_b + t``.

    ``X_b`` is ``...xNx3`` (one pose for N points; batch dims broadcast with ``T_ab``'s) or ``3`` (a
    single point).
    """
    R, t = split_pose(T_ab)
    X = as_float_array(X_b, "X_b", (3,))
    if X.ndim == 1:
        return R @ X + t
    return np.einsum("...ij,...nj->...ni", R, X) + t[..., None, :]


def adjoint(T_ab: np.ndarray) -> np.ndarray:
    """``...x6x6`` adjoint for twists ``[w, v]``: ``T exp(xi) T^-1 = exp(adjoint(T) @ xi)``."""
    R, t = split_pose(T_ab)
    A = np.zeros(R.shape[:-2] + (6, 6))
    A[..., :3, :3] = R
    A[..., 3:, 3:] = R
    A[..., 3:, :3] = skew(t) @ R
    return A


def pose_jacobian_left(points_c: np.ndarray) -> np.ndarray:
    """``d(exp(delta) T X) / d delta`` at ``delta = 0`` for ``p = T X`` (``...x3``) -> ``...x3x6``.

    It is ``[-[p]x | I]``: ``exp(delta) p ~ p + w x p + v``. Pass the points already in the frame
    ``T`` maps into (the camera frame for ``T_cw``).
    """
    p = as_float_array(points_c, "points_c", (3,))
    J = np.zeros(p.shape[:-1] + (3, 6))
    J[..., :3] = -skew(p)
    J[..., 3:] = np.eye(3)
    return J
