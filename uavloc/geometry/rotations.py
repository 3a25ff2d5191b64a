"""Rotations in numpy: skew, SO(3) exp/log, quaternions, axis-angle and named Euler conventions.

Every function is batched over leading dims (``...x3``, ``...x3x3``, ``...x4``) and computes in
float64. Rotation matrices are *active*: ``R @ v`` rotates the vector ``v``; ``R_ab`` maps
coordinates in frame ``b`` to frame ``a``. Quaternions are ``(w, x, y, z)``, Hamilton product
(``quat_to_matrix(p * q) == quat_to_matrix(p) @ quat_to_matrix(q)``), unit norm, and stored with
``w >= 0`` (:func:`quat_canonical`).

Euler sequences follow scipy's ``Rotation.from_euler`` naming: three letters from ``xyz``,
upper case = intrinsic (each rotation about the axis of the frame already rotated), lower case =
extrinsic (each about the fixed axes); ``angles[..., i]`` belongs to ``seq[i]``. So

* ``'ZYX'`` (default; yaw, pitch, roll): ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``,
* ``'XYZ'``: ``R = Rx(a0) @ Ry(a1) @ Rz(a2)``,
* ``'xyz'`` (extrinsic): ``R = Rz(a2) @ Ry(a1) @ Rx(a0)``, the same matrix as ``'ZYX'`` with the
  angles reversed,

with ``Rx(a) = [[1, 0, 0], [0, cos a, -sin a], [0, sin a, cos a]]`` etc. All 12 sequences (Tait-Bryan
and proper Euler) are supported in both cases. Recovered angles lie in ``[-pi, pi]``, the middle one in
``[-pi/2, pi/2]`` (Tait-Bryan) or ``[0, pi]`` (proper Euler). At gimbal lock the third angle of the
sequence is set to 0 (roll for ``'ZYX'``) and the first absorbs the whole rotation about the locked axis.
"""

from __future__ import annotations

import numpy as np

from ._checks import as_float_array

__all__ = [
    "skew",
    "so3_exp",
    "so3_log",
    "quat_multiply",
    "quat_conjugate",
    "quat_normalize",
    "quat_canonical",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_to_rotvec",
    "rotvec_to_quat",
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "euler_to_matrix",
    "matrix_to_euler",
    "euler_to_quat",
    "quat_to_euler",
]

# sin(t)/t, (1-cos t)/t^2 and sin(t/2)/t do not cancel: the closed forms are exact to rounding for any
# t > 0, and the series only stands in below this theta^2, where its truncation is < 1e-24.
_TINY_THETA2 = 1e-8


def skew(v: np.ndarray) -> np.ndarray:
    """``...x3 -> ...x3x3`` cross-product matrix: ``skew(a) @ b == cross(a, b)``."""
    v = as_float_array(v, "v", (3,))
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def _sinc_coeffs(theta2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A = sin(t)/t`` and ``B = (1 - cos t)/t^2`` for ``t = sqrt(theta2)``, exact at 0."""
    small = theta2 < _TINY_THETA2
    t2 = np.where(small, 1.0, theta2)
    t = np.sqrt(t2)
    a_big = np.sin(t) / t
    b_big = 2.0 * np.sin(0.5 * t) ** 2 / t2
    a_small = 1.0 - theta2 / 6.0 * (1.0 - theta2 / 20.0)
    b_small = 0.5 - theta2 / 24.0 * (1.0 - theta2 / 30.0)
    return np.where(small, a_small, a_big), np.where(small, b_small, b_big)


def so3_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vector ``...x3`` (axis * angle, radians) -> rotation matrix ``...x3x3`` (Rodrigues)."""
    w = as_float_array(rotvec, "rotvec", (3,))
    theta2 = np.sum(w * w, axis=-1)
    a, b = _sinc_coeffs(theta2)
    k = skew(w)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation matrix ``...x3x3`` -> rotation vector ``...x3`` with angle in ``[0, pi]``.

    Goes through the quaternion, so it is accurate near 0 and near pi (where ``arccos`` of the trace is
    not). At exactly pi the sign of the axis is the one of the canonical quaternion.
    """
    return quat_to_rotvec(matrix_to_quat(R))


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q`` of ``...x4`` quaternions (w, x, y, z); broadcasts."""
    p = as_float_array(p, "p", (4,))
    q = as_float_array(q, "q", (4,))
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    w = pw * qw - np.sum(pv * qv, axis=-1, keepdims=True)
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return np.concatenate([w, v], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse for unit quaternions) of ``...x4`` quaternions."""
    q = as_float_array(q, "q", (4,))
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Scale ``...x4`` quaternions to unit norm; raises on a zero quaternion."""
    q = as_float_array(q, "q", (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError(
            "q must be non-zero to normalise, got a zero quaternion; pass (1, 0, 0, 0) for identity"
        )
    return q / n


def quat_canonical(q: np.ndarray) -> np.ndarray:
    """Unit quaternion with ``w >= 0`` (if ``w == 0``, the first non-zero of x, y, z is made positive)."""
    q = quat_normalize(q)
    lead = np.argmax(q != 0, axis=-1)[..., None]
    sign = np.where(np.take_along_axis(q, lead, axis=-1) < 0, -1.0, 1.0)
    return q * sign


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """``...x4`` quaternion (w, x, y, z; normalised here) -> ``...x3x3`` rotation matrix."""
    q = quat_normalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """``...x3x3`` rotation matrix -> canonical unit quaternion ``...x4`` (w >= 0).

    Each column of the symmetric 4x4 matrix below is ``4 q_k q``; the column with the largest
    diagonal (``|q_k| >= 1/2``) is normalised, which is accurate for every rotation (Shepperd).
    """
    R = as_float_array(R, "R", (3, 3))
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    m = np.stack(
        [
            np.stack(
                [1 + r[0][0] + r[1][1] + r[2][2], r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]], -1
            ),
            np.stack(
                [r[2][1] - r[1][2], 1 + r[0][0] - r[1][1] - r[2][2], r[0][1] + r[1][0], r[0][2] + r[2][0]], -1
            ),
            np.stack(
                [r[0][2] - r[2][0], r[0][1] + r[1][0], 1 - r[0][0] + r[1][1] - r[2][2], r[1][2] + r[2][1]], -1
            ),
            np.stack(
                [r[1][0] - r[0][1], r[0][2] + r[2][0], r[1][2] + r[2][1], 1 - r[0][0] - r[1][1] + r[2][2]], -1
            ),
        ],
        axis=-2,
    )
    best = np.argmax(np.diagonal(m, axis1=-2, axis2=-1), axis=-1)
    col = np.take_along_axis(m, best[..., None, None], axis=-2)[..., 0, :]
    return quat_canonical(col)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """``...x4`` quaternion -> rotation vector ``...x3`` (angle in ``[0, pi]``)."""
    q = quat_canonical(q)
    w, v = q[..., 0], q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    factor = np.where(n > 0, 2.0 * np.arctan2(n, w) / np.where(n > 0, n, 1.0), 2.0 / np.where(n > 0, 1.0, w))
    return v * factor[..., None]


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vector ``...x3`` -> canonical unit quaternion ``...x4``."""
    w = as_float_array(rotvec, "rotvec", (3,))
    theta2 = np.sum(w * w, axis=-1)
    small = theta2 < _TINY_THETA2
    t = np.sqrt(np.where(small, 1.0, theta2))
    half_sinc = np.where(small, 0.5 - theta2 / 48.0 * (1.0 - theta2 / 80.0), np.sin(0.5 * t) / t)
    q = np.concatenate([np.cos(0.5 * np.sqrt(theta2))[..., None], w * half_sinc[..., None]], axis=-1)
    return quat_canonical(q)


def axis_angle_to_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Axis ``...x3`` (normalised here, must be non-zero) and angle ``...`` (radians) -> ``...x3x3``."""
    axis = as_float_array(axis, "axis", (3,))
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("axis must be non-zero, got a zero vector; use so3_exp(rotvec) for rotation vectors")
    angle = as_float_array(angle, "angle")
    return so3_exp(axis / n * angle[..., None])


def matrix_to_axis_angle(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``...x3x3`` -> (unit axis ``...x3``, angle ``...`` in ``[0, pi]``); axis is +z for the identity."""
    rotvec = so3_log(R)
    angle = np.linalg.norm(rotvec, axis=-1)
    safe = np.where(angle > 0, angle, 1.0)[..., None]
    axis = np.where(angle[..., None] > 0, rotvec / safe, np.array([0.0, 0.0, 1.0]))
    return axis, angle


def _parse_seq(seq: str) -> tuple[list[int], bool]:
    """Euler sequence -> (axis indices, intrinsic?) after checking it is one of the 24 valid names."""
    ok = (
        isinstance(seq, str)
        and len(seq) == 3
        and (seq.isupper() or seq.islower())
        and set(seq.lower()) <= set("xyz")
        and seq[0] != seq[1]
        and seq[1] != seq[2]
    )
    if not ok:
        raise ValueError(
            f"seq must be 3 letters of xyz, all upper case (intrinsic) or all lower case (extrinsic), "
            f"no axis twice in a row (e.g. 'ZYX', 'xyz', 'ZXZ'); got {seq!r}"
        )
    return ["xyz".index(c) for c in seq.lower()], seq.isupper()


def _elementary_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., 1 + axis] = np.sin(0.5 * angle)
    return q


def euler_to_quat(angles: np.ndarray, seq: str = "ZYX") -> np.ndarray:
    """Euler angles ``...x3`` (radians, ``angles[..., i]`` about ``seq[i]``) -> canonical ``...x4``."""
    axes, intrinsic = _parse_seq(seq)
    angles = as_float_array(angles, "angles", (3,))
    qs = [_elementary_quat(ax, angles[..., i]) for i, ax in enumerate(axes)]
    if not intrinsic:
        qs = qs[::-1]
    return quat_canonical(quat_multiply(quat_multiply(qs[0], qs[1]), qs[2]))


def euler_to_matrix(angles: np.ndarray, seq: str = "ZYX") -> np.ndarray:
    """Euler angles ``...x3`` -> rotation matrix ``...x3x3``; see the module docstring for ``seq``."""
    return quat_to_matrix(euler_to_quat(angles, seq))


def quat_to_euler(q: np.ndarray, seq: str = "ZYX") -> np.ndarray:
    """Quaternion ``...x4`` -> Euler angles ``...x3`` for ``seq`` (ranges and gimbal lock: module doc).

    Direct quaternion method of Bernardes & Viollet (2022): the sum and difference of the outer
    half-angles come from two ``atan2``, so there is no ``arcsin`` precision loss near the lock.
    """
    axes, intrinsic = _parse_seq(seq)
    q = quat_normalize(q)
    i, j, k = axes[::-1] if intrinsic else axes  # the extrinsic equivalent of the sequence
    proper = i == k
    if proper:
        k = 3 - i - j
    eps = (i - j) * (j - k) * (k - i) / 2  # Levi-Civita sign of (i, j, k)
    qw, qi, qj, qk = q[..., 0], q[..., 1 + i], q[..., 1 + j], q[..., 1 + k] * eps
    if proper:
        a, b, c, d = qw, qi, qj, qk
    else:
        a, b, c, d = qw - qj, qi + qk, qj + qw, qk - qi
    n_ab, n_cd = np.hypot(a, b), np.hypot(c, d)
    mid = 2.0 * np.arctan2(n_cd, n_ab) - (0.0 if proper else np.pi / 2)
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    first, third = half_sum - half_diff, half_sum + half_diff
    # lock only where rounding alone (< ~1e-15) separates it from exact: zeroing the third angle then
    # moves the matrix by at most 2 pi tol, and the generic branch is exact to rounding everywhere else
    tol = 4e-15 * (n_ab + n_cd)
    lock_zero, lock_pi = n_cd <= tol, n_ab <= tol
    if intrinsic:  # the user's third angle is the extrinsic first one: zero it at the lock
        third = np.where(lock_zero, 2 * half_sum, np.where(lock_pi, 2 * half_diff, third))
        first = np.where(lock_zero | lock_pi, 0.0, first)
    else:
        first = np.where(lock_zero, 2 * half_sum, np.where(lock_pi, -2 * half_diff, first))
        third = np.where(lock_zero | lock_pi, 0.0, third)
    if not proper:
        third = third * eps
    out = np.stack([_wrap(first), mid, _wrap(third)], axis=-1)
    return out[..., ::-1].copy() if intrinsic else out


def matrix_to_euler(R: np.ndarray, seq: str = "ZYX") -> np.ndarray:
    """Rotation matrix ``...x3x3`` -> Euler angles ``...x3`` for ``seq``."""
    return quat_to_euler(matrix_to_quat(R), seq)


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi]`` (keeping ``pi`` rather than mapping it to ``-pi``)."""
    w = np.remainder(a + np.pi, 2 * np.pi) - np.pi
    return np.where((w == -np.pi) & (a > 0), np.pi, w)
