"""NaN-aware bilinear sampling of a raster at fractional (row, col) positions, vectorised.

Positions are in pixel-centre units: ``(r, c) = (0, 0)`` is the centre of the first cell. A sample
is NaN outside ``[0, H-1] x [0, W-1]`` or when a neighbour with non-zero weight is NaN, so nodata
never leaks into heights; a neighbour with zero weight (a sample exactly on a grid line) is ignored.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bilinear"]


def bilinear(grid: np.ndarray, r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Sample float ``grid [H, W]`` at broadcast ``r, c`` -> float64 array (NaN outside / at nodata)."""
    grid = np.asarray(grid)
    r, c = np.broadcast_arrays(np.asarray(r, dtype=np.float64), np.asarray(c, dtype=np.float64))
    H, W = grid.shape
    inside = (r >= 0) & (r <= H - 1) & (c >= 0) & (c <= W - 1)  # False for NaN positions too
    rr = np.where(inside, r, 0.0)
    cc = np.where(inside, c, 0.0)
    r0 = np.minimum(np.floor(rr).astype(np.intp), max(H - 2, 0))
    c0 = np.minimum(np.floor(cc).astype(np.intp), max(W - 2, 0))
    fr, fc = rr - r0, cc - c0
    r1, c1 = np.minimum(r0 + 1, H - 1), np.minimum(c0 + 1, W - 1)
    out = np.zeros(r.shape)
    for rows, cols, w in (
        (r0, c0, (1 - fr) * (1 - fc)),
        (r0, c1, (1 - fr) * fc),
        (r1, c0, fr * (1 - fc)),
        (r1, c1, fr * fc),
    ):
        v = grid[rows, cols].astype(np.float64)
        out += np.where(w == 0, 0.0, w * v)
    out[~inside] = np.nan
    return out
