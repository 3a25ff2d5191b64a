"""Differentiable SO(3) in torch: skew, exp/log, quaternions; the twins of ``uavloc.geometry.rotations``.

Batched over leading dims, any device, float32 or float64. Autograd-safe: the closed forms that
divide by the angle are replaced by their power series below a dtype-dependent threshold, and the
unused branch of every ``torch.where`` is fed a harmless value, so gradients are finite at zero
rotation. Quaternions are ``(w, x, y, z)`` Hamilton, canonical with ``w >= 0``.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "skew",
    "so3_exp",
    "so3_log",
    "quat_multiply",
    "quat_canonical",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_to_rotvec",
    "rotvec_to_quat",
]

# Power series in x = theta^2. Every closed form cancels (in its value or its derivative) for small
# angles; below the threshold the series is used, sized so both sides are accurate to ~1e-13 in
# float64 and ~1e-6 in float32 (values and first derivatives).
_A_SERIES = (1.0, -1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800)  # sin(t)/t
_B_SERIES = (1 / 2, -1 / 24, 1 / 720, -1 / 40320, 1 / 3628800, -1 / 479001600)  # (1-cos t)/t^2
_HALF_SINC_SERIES = (1 / 2, -1 / 48, 1 / 3840, -1 / 645120, 1 / 185794560)  # sin(t/2)/t
_HALF_COS_SERIES = (1.0, -1 / 8, 1 / 384, -1 / 46080, 1 / 10321920, -1 / 3715891200)  # cos(t/2)
_ATAN_SERIES = (1.0, -1 / 3, 1 / 5, -1 / 7, 1 / 9, -1 / 11)  # atan(s)/s in s^2


def series_threshold(dtype: torch.dtype, float64_value: float, low_precision_value: float = 1.0) -> float:
    """The theta^2 below which a series replaces a closed form: tighter in float64."""
    return float64_value if dtype == torch.float64 else low_precision_value


def poly(x: Tensor, coeffs: tuple[float, ...]) -> Tensor:
    """Horner evaluation of ``sum_i coeffs[i] * x**i``."""
    out = torch.full_like(x, coeffs[-1])
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def _check(x: Tensor, name: str, last: tuple[int, ...]) -> Tensor:
    if not isinstance(x, Tensor):
        raise ValueError(
            f"{name} must be a torch.Tensor, got {type(x).__name__}; wrap it with torch.as_tensor"
        )
    if x.ndim < len(last) or tuple(x.shape[x.ndim - len(last) :]) != last:
        dims = ", ".join(["..."] + [str(d) for d in last])
        raise ValueError(f"{name} must have shape ({dims}), got {tuple(x.shape)}")
    if not x.is_floating_point():
        raise ValueError(f"{name} must be a floating-point tensor, got {x.dtype}; call .float() or .double()")
    return x


def skew(v: Tensor) -> Tensor:
    """``...x3 -> ...x3x3`` cross-product matrix."""
    _check(v, "v", (3,))
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(v.shape[:-1] + (3, 3))


def sinc_coeffs(theta2: Tensor) -> tuple[Tensor, Tensor]:
    """``A = sin(t)/t`` and ``B = (1 - cos t)/t^2`` of ``t = sqrt(theta2)``, smooth through 0."""
    small = theta2 < series_threshold(theta2.dtype, 0.02)
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = torch.sqrt(t2)
    a = torch.where(small, poly(theta2, _A_SERIES), torch.sin(t) / t)
    b = torch.where(small, poly(theta2, _B_SERIES), 2.0 * torch.sin(0.5 * t) ** 2 / t2)
    return a, b


def so3_exp(rotvec: Tensor) -> Tensor:
    """Rotation vector ``...x3`` -> rotation matrix ``...x3x3``."""
    _check(rotvec, "rotvec", (3,))
    theta2 = (rotvec * rotvec).sum(-1)
    a, b = sinc_coeffs(theta2)
    k = skew(rotvec)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def so3_log(R: Tensor) -> Tensor:
    """Rotation matrix ``...x3x3`` -> rotation vector ``...x3`` (angle in ``[0, pi]``), via the quaternion."""
    return quat_to_rotvec(matrix_to_quat(R))


def quat_multiply(p: Tensor, q: Tensor) -> Tensor:
    """Hamilton product ``p * q`` of ``...x4`` quaternions (broadcasts)."""
    _check(p, "p", (4,))
    _check(q, "q", (4,))
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    pv, qv = torch.broadcast_tensors(pv, qv)
    w = pw * qw - (pv * qv).sum(-1, keepdim=True)
    v = pw * qv + qw * pv + torch.linalg.cross(pv, qv, dim=-1)
    return torch.cat([w, v], dim=-1)


def quat_canonical(q: Tensor) -> Tensor:
    """Normalise and make ``w >= 0`` (if ``w == 0``, the first non-zero of x, y, z positive)."""
    _check(q, "q", (4,))
    q = q / torch.linalg.norm(q, dim=-1, keepdim=True)
    lead = torch.argmax((q != 0).to(torch.int8), dim=-1, keepdim=True)
    return torch.where(torch.gather(q, -1, lead) < 0, -q, q)


def quat_to_matrix(q: Tensor) -> Tensor:
    """``...x4`` quaternion (normalised here) -> ``...x3x3``."""
    _check(q, "q", (4,))
    q = q / torch.linalg.norm(q, dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]  # fmt: skip
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(R: Tensor) -> Tensor:
    """``...x3x3`` -> canonical quaternion ``...x4`` (Shepperd: normalise the best-conditioned column).

    Column ``k`` of the symmetric 4x4 matrix is ``4 q_k q``; the chosen one has norm >= 1, so the
    normalisation (and its gradient) is always safe.
    """
    _check(R, "R", (3, 3))
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    m = torch.stack(
        [
            1 + r[0][0] + r[1][1] + r[2][2], r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1],
            r[2][1] - r[1][2], 1 + r[0][0] - r[1][1] - r[2][2], r[0][1] + r[1][0], r[0][2] + r[2][0],
            r[0][2] - r[2][0], r[0][1] + r[1][0], 1 - r[0][0] + r[1][1] - r[2][2], r[1][2] + r[2][1],
            r[1][0] - r[0][1], r[0][2] + r[2][0], r[1][2] + r[2][1], 1 - r[0][0] - r[1][1] + r[2][2],
        ],
        dim=-1,
    ).reshape(R.shape[:-2] + (4, 4))  # fmt: skip
    best = torch.argmax(torch.diagonal(m, dim1=-2, dim2=-1), dim=-1)
    idx = best[..., None, None].expand(best.shape + (1, 4))
    return quat_canonical(torch.gather(m, -2, idx)[..., 0, :])


def quat_to_rotvec(q: Tensor) -> Tensor:
    """``...x4`` quaternion -> rotation vector ``...x3`` (angle in ``[0, pi]``)."""
    q = quat_canonical(q)
    w, v = q[..., 0], q[..., 1:]
    n2 = (v * v).sum(-1)
    small = n2 < series_threshold(q.dtype, 1e-3, 0.1)
    n = torch.sqrt(torch.where(small, torch.ones_like(n2), n2))
    w_safe = torch.where(small, w, torch.ones_like(w))  # w > 0.9 wherever the series is used
    series = 2.0 / w_safe * poly(n2 / (w_safe * w_safe), _ATAN_SERIES)
    factor = torch.where(small, series, 2.0 * torch.atan2(n, w) / n)
    return v * factor[..., None]


def rotvec_to_quat(rotvec: Tensor) -> Tensor:
    """Rotation vector ``...x3`` -> canonical quaternion ``...x4``."""
    _check(rotvec, "rotvec", (3,))
    theta2 = (rotvec * rotvec).sum(-1)
    small = theta2 < series_threshold(theta2.dtype, 0.02)
    t = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    half_sinc = torch.where(small, poly(theta2, _HALF_SINC_SERIES), torch.sin(0.5 * t) / t)
    half_cos = torch.where(small, poly(theta2, _HALF_COS_SERIES), torch.cos(0.5 * t))
    return quat_canonical(torch.cat([half_cos[..., None], rotvec * half_sinc[..., None]], dim=-1))
