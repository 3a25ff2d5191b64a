"""Differentiable OpenCV pinhole projection in torch; the twin of ``uavloc.geometry.camera``.

Intrinsics travel as tensors so they can be batched and learned: ``intrinsics ...x4`` =
``(fx, fy, cx, cy)`` and ``dist ...x5`` = ``(k1, k2, p1, p2, k3)`` (or ``None`` for none). They
broadcast against the leading dims of the points, so use ``(B, 1, 4)`` for points ``(B, N, 3)``.
Pixel centres are at integer coordinates; depth is camera-space ``z``.
"""

from __future__ import annotations

import torch
from torch import Tensor

from uavloc.geometry.camera import PinholeCamera

from .so3 import _check

__all__ = [
    "camera_tensors",
    "distort",
    "distort_jacobian",
    "undistort",
    "project",
    "project_jacobian",
    "unproject",
]


def camera_tensors(
    camera: PinholeCamera, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> tuple[Tensor, Tensor]:
    """``PinholeCamera`` -> (``intrinsics (4,)``, ``dist (5,)``) tensors."""
    intr = torch.tensor([camera.fx, camera.fy, camera.cx, camera.cy], dtype=dtype, device=device)
    return intr, torch.tensor(camera.dist, dtype=dtype, device=device)


def _coeffs(dist: Tensor) -> list[Tensor]:
    _check(dist, "dist", (5,))
    return list(dist.unbind(-1))


def distort(xn: Tensor, dist: Tensor | None) -> Tensor:
    """Undistorted normalised ``...x2`` -> distorted normalised ``...x2``."""
    _check(xn, "xn", (2,))
    if dist is None:
        return xn
    k1, k2, p1, p2, k3 = _coeffs(dist)
    x, y = xn.unbind(-1)
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xy = x * y
    xd = x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy
    return torch.stack([xd, yd], dim=-1)


def distort_jacobian(xn: Tensor, dist: Tensor | None) -> Tensor:
    """``d distort / d xn`` -> ``...x2x2`` (symmetric)."""
    _check(xn, "xn", (2,))
    if dist is None:
        eye = torch.eye(2, dtype=xn.dtype, device=xn.device)
        return eye.expand(xn.shape[:-1] + (2, 2))
    k1, k2, p1, p2, k3 = _coeffs(dist)
    x, y = xn.unbind(-1)
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    d_radial = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    off = 2 * x * y * d_radial + 2 * p1 * x + 2 * p2 * y
    j00 = radial + 2 * x * x * d_radial + 2 * p1 * y + 6 * p2 * x
    j11 = radial + 2 * y * y * d_radial + 6 * p1 * y + 2 * p2 * x
    return torch.stack([j00, off, off, j11], dim=-1).reshape(j00.shape + (2, 2))


def undistort(xd: Tensor, dist: Tensor | None, iters: int = 8) -> Tensor:
    """Distorted normalised ``...x2`` -> undistorted, by ``iters`` unrolled Newton steps from ``xd``.

    A fixed count keeps it graph- and compile-friendly; 8 steps reach rounding level in float64 for
    realistic lenses inside the image. Unlike the numpy version, non-invertible points are not masked.
    """
    _check(xd, "xd", (2,))
    if dist is None:
        return xd
    x = xd
    for _ in range(iters):
        J = distort_jacobian(x, dist)
        r = distort(x, dist) - xd
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        step0 = J[..., 1, 1] * r[..., 0] - J[..., 0, 1] * r[..., 1]
        step1 = J[..., 0, 0] * r[..., 1] - J[..., 1, 0] * r[..., 0]
        x = x - torch.stack([step0, step1], dim=-1) / det[..., None]
    return x


def project(
    points_c: Tensor, intrinsics: Tensor, dist: Tensor | None = None, eps: float = 1e-6
) -> tuple[Tensor, Tensor]:
    """Camera-frame points ``...x3`` -> (pixels ``...x2``, valid ``...`` = ``z > eps``).

    ``z`` is clamped to ``eps`` for invalid points: finite values and zero gradient through ``z`` there.
    """
    _check(points_c, "points_c", (3,))
    _check(intrinsics, "intrinsics", (4,))
    z = points_c[..., 2]
    valid = z > eps
    xn = points_c[..., :2] / z.clamp(min=eps)[..., None]
    xd = distort(xn, dist)
    return xd * intrinsics[..., :2] + intrinsics[..., 2:], valid


def project_jacobian(
    points_c: Tensor, intrinsics: Tensor, dist: Tensor | None = None, eps: float = 1e-6
) -> Tensor:
    """``d uv / d points_c`` (distortion included) -> ``...x2x3``."""
    _check(points_c, "points_c", (3,))
    _check(intrinsics, "intrinsics", (4,))
    inv_z = 1.0 / points_c[..., 2].clamp(min=eps)
    xn = points_c[..., :2] * inv_z[..., None]
    zero = torch.zeros_like(inv_z)
    dn = torch.stack([inv_z, zero, -xn[..., 0] * inv_z, zero, inv_z, -xn[..., 1] * inv_z], dim=-1)
    dn = dn.reshape(inv_z.shape + (2, 3))
    return intrinsics[..., :2, None] * (distort_jacobian(xn, dist) @ dn)


def unproject(
    uv: Tensor, depth: Tensor, intrinsics: Tensor, dist: Tensor | None = None, iters: int = 8
) -> Tensor:
    """Pixels ``...x2`` and z-depth ``...`` -> camera-frame points ``...x3``."""
    _check(uv, "uv", (2,))
    _check(intrinsics, "intrinsics", (4,))
    xn = undistort((uv - intrinsics[..., 2:]) / intrinsics[..., :2], dist, iters)
    depth = depth[..., None]
    return torch.cat([xn * depth, depth.expand(xn.shape[:-1] + (1,))], dim=-1)
