"""The OpenCV pinhole camera with (k1, k2, p1, p2, k3) distortion, in numpy.

Conventions (DESIGN.md): camera frame x right, y down, z forward; pixel centres at integer
coordinates, so the image covers ``[-0.5, width - 0.5) x [-0.5, height - 0.5)``. Normalised
coordinates are ``(X/Z, Y/Z)`` before distortion ("undistorted") or after ("distorted");
``uv = (fx * xd + cx, fy * yd + cy)``. Depth is camera-space ``z`` (not the ray length).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import as_float_array

__all__ = ["PinholeCamera"]

_FIELDS = ("width", "height", "fx", "fy", "cx", "cy")
_MODEL = "opencv_pinhole"


def _positive_int(value: Any, name: str) -> int:
    try:
        ok = float(value) == int(value) and int(value) > 0
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or isinstance(value, bool):
        raise ValueError(f"{name} must be a positive integer number of pixels, got {value!r}")
    return int(value)


def _finite(value: Any, name: str, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or (positive and v <= 0):
        what = "a finite positive focal length in pixels" if positive else "a finite number of pixels"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return v


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of one image size; ``dist = (k1, k2, p1, p2, k3)`` as in OpenCV (zeros = ideal)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "width", _positive_int(self.width, "width"))
        set_(self, "height", _positive_int(self.height, "height"))
        for name in ("fx", "fy"):
            set_(self, name, _finite(getattr(self, name), name, positive=True))
        for name in ("cx", "cy"):
            set_(self, name, _finite(getattr(self, name), name))
        d = np.asarray(self.dist, dtype=np.float64).ravel() if self.dist is not None else np.zeros(5)
        if d.size == 4:
            d = np.append(d, 0.0)
        if d.size != 5 or not np.all(np.isfinite(d)):
            raise ValueError(
                f"dist must be 4 or 5 finite OpenCV coefficients (k1, k2, p1, p2[, k3]), got {self.dist!r}; "
                "rational/thin-prism models are not supported"
            )
        set_(self, "dist", tuple(float(v) for v in d))

    # ------------------------------------------------------------------ construction and I/O
    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return any(v != 0.0 for v in self.dist)

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int, dist: Any = None) -> PinholeCamera:
        """Build from a 3x3 ``K`` (zero skew, ``K[2] == [0, 0, 1]``) and the image size."""
        K = as_float_array(K, "K", (3, 3))
        if K.ndim != 2 or K[0, 1] != 0 or K[1, 0] != 0 or not np.allclose(K[2], [0, 0, 1]):
            raise ValueError(f"K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got {K.tolist()}")
        dist = (0.0,) * 5 if dist is None else dist
        return cls(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (plain ints/floats/lists); inverse of :meth:`from_dict`."""
        out: dict[str, Any] = {"model": _MODEL}
        out.update({name: getattr(self, name) for name in _FIELDS})
        out["dist"] = list(self.dist)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PinholeCamera:
        """Parse :meth:`to_dict` output; ``model`` and ``dist`` are optional, unknown keys are refused."""
        if not isinstance(d, dict):
            raise ValueError(f"camera must be a dict with keys {', '.join(_FIELDS)}, got {type(d).__name__}")
        missing = [k for k in _FIELDS if k not in d]
        unknown = sorted(set(d) - set(_FIELDS) - {"model", "dist"})
        if missing or unknown:
            raise ValueError(
                f"camera dict: missing keys {missing}, unknown keys {unknown}; "
                f"expected {', '.join(_FIELDS)} and optional model, dist"
            )
        if d.get("model", _MODEL) != _MODEL:
            raise ValueError(f"camera model must be {_MODEL!r}, got {d['model']!r}")
        return cls(*(d[k] for k in _FIELDS), dist=d.get("dist", (0.0,) * 5))

    def scaled(self, s: float) -> PinholeCamera:
        """Camera of the image resized by factor ``s``: size rounded, ``f' = f s``, ``c' = (c + 0.5) s - 0.5``.

        The intrinsics use exactly ``s``; when ``width * s`` is not an integer use :meth:`resized`,
        which takes the per-axis factor from the new size.
        """
        s = _finite(s, "s", positive=True)
        w, h = max(1, round(self.width * s)), max(1, round(self.height * s))
        return self._rescaled(w, h, s, s)

    def resized(self, width: int, height: int) -> PinholeCamera:
        """Camera of the image resized (e.g. ``cv2.resize``) to ``width x height``, per-axis factors."""
        width, height = _positive_int(width, "width"), _positive_int(height, "height")
        return self._rescaled(width, height, width / self.width, height / self.height)

    def _rescaled(self, w: int, h: int, sx: float, sy: float) -> PinholeCamera:
        return PinholeCamera(
            w,
            h,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            self.dist,
        )

    # ------------------------------------------------------------------ distortion
    def distort(self, xn: np.ndarray) -> np.ndarray:
        """Undistorted normalised ``...x2`` -> distorted normalised ``...x2`` (OpenCV model)."""
        xn = as_float_array(xn, "xn", (2,))
        k1, k2, p1, p2, k3 = self.dist
        x, y = xn[..., 0], xn[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xy = x * y
        xd = x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy
        return np.stack([xd, yd], axis=-1)

    def distort_jacobian(self, xn: np.ndarray) -> np.ndarray:
        """``d distort / d xn`` at undistorted normalised ``...x2`` -> ``...x2x2`` (it is symmetric)."""
        xn = as_float_array(xn, "xn", (2,))
        k1, k2, p1, p2, k3 = self.dist
        x, y = xn[..., 0], xn[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        d_radial = k1 + r2 * (2 * k2 + 3 * k3 * r2)
        off = 2 * x * y * d_radial + 2 * p1 * x + 2 * p2 * y
        J = np.empty(xn.shape[:-1] + (2, 2))
        J[..., 0, 0] = radial + 2 * x * x * d_radial + 2 * p1 * y + 6 * p2 * x
        J[..., 0, 1] = off
        J[..., 1, 0] = off
        J[..., 1, 1] = radial + 2 * y * y * d_radial + 6 * p1 * y + 2 * p2 * x
        return J

    def undistort(self, xd: np.ndarray, max_iter: int = 20) -> np.ndarray:
        """Distorted normalised ``...x2`` -> undistorted normalised ``...x2`` (Newton, from ``x = xd``).

        Converges to rounding level wherever the model is invertible. Points with no inverse inside
        the fold of the distortion (residual above 1e-12 or a non-positive Jacobian determinant at the
        solution, i.e. beyond the radius where the distortion turns back) come back as NaN.
        """
        xd = as_float_array(xd, "xd", (2,))
        if not self.has_distortion:
            return xd.copy()
        x = xd.copy()
        with np.errstate(over="ignore", invalid="ignore"):  # diverging points end as NaN below
            for _ in range(max_iter):
                step = _solve2(self.distort_jacobian(x), self.distort(x) - xd)
                x = x - step
                if not np.any(np.abs(step) > 1e-15 * (1.0 + np.abs(x))):
                    break
            residual = np.max(np.abs(self.distort(x) - xd), axis=-1)
            tol = 1e-12 * (1.0 + np.max(np.abs(xd), axis=-1))
            ok = (residual <= tol) & (np.linalg.det(self.distort_jacobian(x)) > 0)
        return np.where(ok[..., None], x, np.nan)

    # ------------------------------------------------------------------ projection
    def project(self, points_c: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points ``...x3`` -> (pixels ``...x2``, valid ``...`` = ``z > eps``).

        Invalid points are projected with ``z`` clamped to ``eps``: finite but meaningless, so a masked
        sum stays finite (``0 * inf`` would not be).
        """
        p = as_float_array(points_c, "points_c", (3,))
        z = p[..., 2]
        valid = z > eps
        xn = p[..., :2] / np.maximum(z, eps)[..., None]
        return self.normalized_to_pixel(xn), valid

    def normalized_to_pixel(self, xn: np.ndarray) -> np.ndarray:
        """Undistorted normalised ``...x2`` -> pixels ``...x2`` (distortion applied)."""
        xd = self.distort(xn)
        return np.stack([self.fx * xd[..., 0] + self.cx, self.fy * xd[..., 1] + self.cy], axis=-1)

    def pixel_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Pixels ``...x2`` -> undistorted normalised ``...x2`` (``cv2.undistortPoints`` without ``P``)."""
        uv = as_float_array(uv, "uv", (2,))
        xd = np.stack([(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy], axis=-1)
        return self.undistort(xd)

    def undistort_points(self, uv: np.ndarray) -> np.ndarray:
        """Distorted pixels ``...x2`` -> ideal pixels of the same ``K`` (``cv2.undistortPoints(.., P=K)``)."""
        xn = self.pixel_to_normalized(uv)
        return np.stack([self.fx * xn[..., 0] + self.cx, self.fy * xn[..., 1] + self.cy], axis=-1)

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels ``...x2`` and z-depth ``...`` (broadcast) -> camera-frame points ``...x3``."""
        xn = self.pixel_to_normalized(uv)
        depth = as_float_array(depth, "depth")
        try:
            z = np.broadcast_to(depth, np.broadcast_shapes(depth.shape, xn.shape[:-1]))
        except ValueError:
            raise ValueError(
                f"depth shape {depth.shape} does not broadcast with uv shape {xn.shape}"
            ) from None
        return np.concatenate([xn * z[..., None], z[..., None]], axis=-1)

    def project_jacobian(self, points_c: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """``d uv / d points_c`` (distortion included) -> ``...x2x3``; ``z`` clamped to ``eps`` as in project."""
        p = as_float_array(points_c, "points_c", (3,))
        inv_z = 1.0 / np.maximum(p[..., 2], eps)
        xn = p[..., :2] * inv_z[..., None]
        dn = np.zeros(p.shape[:-1] + (2, 3))
        dn[..., 0, 0] = inv_z
        dn[..., 1, 1] = inv_z
        dn[..., :, 2] = -xn * inv_z[..., None]
        J = self.distort_jacobian(xn) @ dn
        return J * np.array([self.fx, self.fy])[:, None]

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """``...x2`` -> bool ``...``: inside ``[-0.5 + m, W - 0.5 - m) x [-0.5 + m, H - 0.5 - m)``.

        With ``margin = 0`` this is exactly "``floor(uv + 0.5)`` is a pixel of the image".
        """
        uv = as_float_array(uv, "uv", (2,))
        u, v = uv[..., 0], uv[..., 1]
        lo = -0.5 + margin
        return (u >= lo) & (v >= lo) & (u < self.width - 0.5 - margin) & (v < self.height - 0.5 - margin)


def _solve2(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve batched 2x2 systems ``A x = b`` in closed form (``A ...x2x2``, ``b ...x2``)."""
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    det = np.where(det == 0, np.finfo(np.float64).tiny, det)
    x0 = (A[..., 1, 1] * b[..., 0] - A[..., 0, 1] * b[..., 1]) / det
    x1 = (A[..., 0, 0] * b[..., 1] - A[..., 1, 0] * b[..., 0]) / det
    return np.stack([x0, x1], axis=-1)
