"""The JNGO inner loop fused in one numba kernel; the vectorised numpy path in ``jngo.py`` is the fallback.

Per hypothesis and anchor: project, gather the four bilinear taps of the C channels once, accumulate
in registers the channel sums the normal equations need (|r|^2, gx.gx, gx.gy, gy.gy, gx.r, gy.r,
DESIGN.md's cost note), weight by the robust derivative and the confidences, and add the anchor's
2x6 Jacobian rows into J^T W J and J^T W r. No [M,N,C] temporaries: those bound the numpy path
(memory traffic, not arithmetic). numba compiles it on first use and caches it on disk.
"""

from __future__ import annotations

import logging

import numpy as np

from uavloc.numba_support import HAVE_NUMBA, numba  # numpy paths run without it

log = logging.getLogger(__name__)

ROBUST_CODES = {"l2": 0, "huber": 1, "cauchy": 2, "barron": 3}


def _robust_py(s, code, scale, alpha):
    """(rho(s), rho'(s)) of one squared norm, as ``jngo.robust_cost``."""
    c2 = scale * scale
    if code == 3:  # barron: its limits first
        if abs(alpha) < 1e-6:
            code = 2
        elif abs(alpha - 2.0) < 1e-6:
            code = 0
        else:
            b = abs(alpha - 2.0)
            base = s / (c2 * b) + 1.0
            return 2 * c2 * b / alpha * (base ** (alpha / 2) - 1.0), base ** (alpha / 2 - 1.0)
    if code == 0:
        return s, 1.0
    if code == 1:
        if s <= c2:
            return s, 1.0
        norm = np.sqrt(max(s, 1e-12))
        return 2 * scale * norm - c2, scale / norm
    return c2 * np.log1p(s / c2), 1.0 / (1.0 + s / c2)


def _normal_equations_py(rows, confidence, ref, ref_conf, T, anchors, K, height, width, code, scale, alpha,
                         use_conf, want_h):  # fmt: skip
    """Per hypothesis: H [6,6], g [6], sum(support*rho), sum(support), #valid: the whole JNGO inner loop."""
    M = T.shape[0]
    N = anchors.shape[0]
    C = rows.shape[1]
    fx, fy, cx, cy = K[0], K[1], K[2], K[3]
    H = np.zeros((M, 6, 6))
    g = np.zeros((M, 6))
    stats = np.zeros((M, 3))
    right = 1 if width > 1 else 0
    down = width if height > 1 else 0
    ju = np.zeros(6)
    jv = np.zeros(6)
    for m in range(M):
        for n in range(N):
            X, Y, Z = anchors[n, 0], anchors[n, 1], anchors[n, 2]
            x = T[m, 0, 0] * X + T[m, 0, 1] * Y + T[m, 0, 2] * Z + T[m, 0, 3]
            y = T[m, 1, 0] * X + T[m, 1, 1] * Y + T[m, 1, 2] * Z + T[m, 1, 3]
            z = T[m, 2, 0] * X + T[m, 2, 1] * Y + T[m, 2, 2] * Z + T[m, 2, 3]
            if not z > 1e-6:
                continue
            iz = 1.0 / z
            u = fx * x * iz + cx
            v = fy * y * iz + cy
            if not ((u >= 0) and (u <= width - 1) and (v >= 0) and (v <= height - 1)):
                continue
            u0 = min(np.floor(u), max(width - 2, 0))
            v0 = min(np.floor(v), max(height - 2, 0))
            a = np.float32(u - u0)
            b = np.float32(v - v0)
            i00 = int(v0) * width + int(u0)
            i10, i01, i11 = i00 + right, i00 + down, i00 + down + right
            rr = gxgx = gxgy = gygy = gxr = gyr = np.float32(0.0)
            for c in range(C):
                f00, f10, f01, f11 = rows[i00, c], rows[i10, c], rows[i01, c], rows[i11, c]
                d_top = f10 - f00
                d_bottom = f11 - f01
                top = f00 + a * d_top
                gy = f01 + a * d_bottom - top
                r = top + b * gy - ref[n, c]
                gx = d_top + b * (d_bottom - d_top)
                rr += r * r
                gxgx += gx * gx
                gxgy += gx * gy
                gygy += gy * gy
                gxr += gx * r
                gyr += gy * r
            support = 1.0
            if use_conf:
                c00, c10, c01, c11 = confidence[i00], confidence[i10], confidence[i01], confidence[i11]
                c_top = c00 + a * (c10 - c00)
                support = float(c_top + b * (c01 + a * (c11 - c01) - c_top)) * ref_conf[n]
            rho, drho = _robust(float(rr), code, scale, alpha)
            stats[m, 0] += support * rho
            stats[m, 1] += support
            stats[m, 2] += 1.0
            if not want_h:
                continue
            w = drho * support
            xn = x * iz
            yn = y * iz
            ju[0], ju[1], ju[2], ju[3], ju[4], ju[5] = (
                -xn * y * iz,
                1.0 + xn * x * iz,
                -y * iz,
                iz,
                0.0,
                -xn * iz,
            )
            jv[0], jv[1], jv[2], jv[3], jv[4], jv[5] = (
                -(1.0 + yn * y * iz),
                yn * x * iz,
                x * iz,
                0.0,
                iz,
                -yn * iz,
            )
            for i in range(6):
                ju[i] *= fx
                jv[i] *= fy
            axx, axy, ayy = w * gxgx, w * gxgy, w * gygy
            for i in range(6):
                lu = axx * ju[i] + axy * jv[i]
                lv = axy * ju[i] + ayy * jv[i]
                for j in range(i, 6):
                    H[m, i, j] += lu * ju[j] + lv * jv[j]
                g[m, i] += w * (gxr * ju[i] + gyr * jv[i])
        for i in range(6):
            for j in range(i):
                H[m, i, j] = H[m, j, i]
    return H, g, stats


if HAVE_NUMBA:
    _robust = numba.njit(cache=True, nogil=True, inline="always")(_robust_py)
    _ne_kernel = numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz"})(
        _normal_equations_py
    )
else:  # pragma: no cover
    _robust = _robust_py
    _ne_kernel = None


def normal_equations_fused(level, anchors: np.ndarray, T: np.ndarray, robust: str, scale: float, alpha: float,
                           use_confidence: bool, want_h: bool = True):  # fmt: skip
    """(H [M,6,6], g [M,6], cost numerator [M], support [M], valid count [M]) of a float32 ``LevelMaps``."""
    height, width, _ = level.features.shape
    H, g, stats = _ne_kernel(
        level.rows, level.confidence_flat, level.ref_rows, np.ascontiguousarray(level.ref_confidence, np.float64),
        np.ascontiguousarray(T, np.float64), np.ascontiguousarray(anchors, np.float64),
        np.asarray(level.intrinsics, np.float64), height, width, ROBUST_CODES[robust], float(scale), float(alpha),
        bool(use_confidence), bool(want_h),
    )  # fmt: skip
    return H, g, stats[:, 0], stats[:, 1], stats[:, 2]
