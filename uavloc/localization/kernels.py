"""Fused per-point kernel of the JNGO inner loop (numba), with the vectorised numpy path as fallback.

For each projected anchor it gathers the four bilinear taps of the C feature channels once and
accumulates, in registers, the channel sums the normal equations need (|r|^2, gx.gx, gx.gy, gy.gy,
gx.r, gy.r) plus the bilinear confidence: no [M,N,C] temporaries, which is what bounds the numpy
path (memory traffic, not arithmetic). numba compiles it on first use (cached on disk).
"""

from __future__ import annotations

import logging
import os

import numpy as np

log = logging.getLogger(__name__)

SUM_KEYS = ("rr", "gxgx", "gxgy", "gygy", "gxr", "gyr", "confidence")

try:  # numba is optional: without it (or with UAVLOC_NO_NUMBA=1) the numpy path runs
    if os.environ.get("UAVLOC_NO_NUMBA"):
        raise ImportError("disabled by UAVLOC_NO_NUMBA")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the install
    numba = None
    HAVE_NUMBA = False


def _residual_sums_py(rows, confidence, ref, uv, height, width, n_anchors, with_gradients):
    """The kernel's body in plain Python loops (compiled by numba; never called uncompiled in hot paths)."""
    P = uv.shape[0]
    C = rows.shape[1]
    out = np.zeros((P, 7), dtype=np.float32)
    inside = np.zeros(P, dtype=np.bool_)
    right = 1 if width > 1 else 0
    down = width if height > 1 else 0
    for p in range(P):
        u, v = uv[p, 0], uv[p, 1]
        if not (np.isfinite(u) and np.isfinite(v)):
            u, v = -1.0, -1.0
        inside[p] = (u >= 0) and (u <= width - 1) and (v >= 0) and (v <= height - 1)
        uc = min(max(u, 0.0), width - 1.0)
        vc = min(max(v, 0.0), height - 1.0)
        u0 = min(np.floor(uc), max(width - 2, 0))
        v0 = min(np.floor(vc), max(height - 2, 0))
        a, b = np.float32(uc - u0), np.float32(vc - v0)
        i00 = int(v0) * width + int(u0)
        i10, i01, i11 = i00 + right, i00 + down, i00 + down + right
        n = p % n_anchors
        rr = gxgx = gxgy = gygy = gxr = gyr = np.float32(0.0)
        for c in range(C):
            f00, f10, f01, f11 = rows[i00, c], rows[i10, c], rows[i01, c], rows[i11, c]
            d_top = f10 - f00
            d_bottom = f11 - f01
            top = f00 + a * d_top
            gy = f01 + a * d_bottom - top
            r = top + b * gy - ref[n, c]
            rr += r * r
            if with_gradients:
                gx = d_top + b * (d_bottom - d_top)
                gxgx += gx * gx
                gxgy += gx * gy
                gygy += gy * gy
                gxr += gx * r
                gyr += gy * r
        c00, c10, c01, c11 = confidence[i00], confidence[i10], confidence[i01], confidence[i11]
        c_top = c00 + a * (c10 - c00)
        out[p, 0], out[p, 1], out[p, 2], out[p, 3] = rr, gxgx, gxgy, gygy
        out[p, 4], out[p, 5] = gxr, gyr
        out[p, 6] = c_top + b * (c01 + a * (c11 - c01) - c_top)
    return out, inside


_kernel = numba.njit(cache=True, fastmath=False, nogil=True)(_residual_sums_py) if HAVE_NUMBA else None


def residual_sums_fused(
    rows: np.ndarray,
    confidence: np.ndarray,
    ref: np.ndarray,
    uv: np.ndarray,
    height: int,
    width: int,
    with_gradients: bool,
) -> dict[str, np.ndarray]:
    """Channel sums [M,N] for ``uv`` [M,N,2] (see ``LevelMaps.residual_sums``); needs numba."""
    M, N = uv.shape[:2]
    out, inside = _kernel(
        rows, confidence, ref, np.ascontiguousarray(uv.reshape(-1, 2), dtype=np.float32), height, width, N,
        with_gradients,
    )  # fmt: skip
    sums = {k: out[:, i].reshape(M, N) for i, k in enumerate(SUM_KEYS)}
    sums["inside"] = inside.reshape(M, N)
    return sums
