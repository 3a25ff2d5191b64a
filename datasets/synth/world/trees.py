"""Individual trees on a jittered world lattice: one candidate per cell, kept by a per-cell density.

Crowns are found per pixel among the 3x3 neighbouring cells (Worley-style), so any grid - the
2 m DSM or the 0.5 m orthophoto - sees the same trees at the same places with the same sizes.
Per-cell parameters live in small lattice arrays and pixels only gather from them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid
from .noise import Extent


@dataclass
class Crowns:
    """Per-pixel result: ``cover`` (0 = no crown, 1 = crown centre), tree index (-1 none), offset from
    the crown centre in units of its radius (``dx``, ``dy``), tree height (m)."""

    cover: np.ndarray
    index: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    height: np.ndarray


class TreeField:
    """Tree candidates on cells of ``cell_m``; `set_density` decides which exist."""

    def __init__(
        self,
        seed: np.random.SeedSequence,
        extent: Extent,
        cell_m: float = 5.5,
        radius_m: tuple[float, float] = (2.2, 4.2),
        height_m: tuple[float, float] = (9.0, 24.0),
    ):
        self.cell = float(cell_m)
        self.x_org, self.y_org = extent.x_min - self.cell, extent.y_min - self.cell
        self.nx = int(np.ceil((extent.x_max - self.x_org) / self.cell)) + 2
        self.ny = int(np.ceil((extent.y_max - self.y_org) / self.cell)) + 2
        rng = np.random.default_rng(seed)
        shape = (self.ny, self.nx)
        self.jx = rng.uniform(0.15, 0.85, shape).astype(np.float32)
        self.jy = rng.uniform(0.15, 0.85, shape).astype(np.float32)
        self.radius = rng.uniform(*radius_m, shape).astype(np.float32)
        self.height = rng.uniform(*height_m, shape).astype(np.float32)
        self.pick = rng.uniform(0.0, 1.0, shape).astype(np.float32)
        self.tint = rng.uniform(0.0, 1.0, shape).astype(np.float32)  # colour choice
        self.tone = rng.uniform(0.0, 1.0, shape).astype(np.float32)  # brightness
        self.exists = np.zeros(shape, bool)
        self.near = np.zeros(shape, bool)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """ENU x, y of every candidate ``[ny, nx]``."""
        iy, ix = np.mgrid[0 : self.ny, 0 : self.nx]
        return self.x_org + (ix + self.jx) * self.cell, self.y_org + (iy + self.jy) * self.cell

    def set_density(self, density: np.ndarray) -> None:
        """``density`` ``[ny, nx]`` in [0, 1] (e.g. sampled from land-cover rasters at the centres)."""
        self.exists = self.pick < density
        near = self.exists.copy()
        near[1:] |= self.exists[:-1]
        near[:-1] |= self.exists[1:]
        near[:, 1:] |= near[:, :-1].copy()
        near[:, :-1] |= near[:, 1:].copy()
        self.near = near

    def scale(self, factor: np.ndarray) -> None:
        """Scale radius and height per cell (e.g. small ornamental trees in gardens)."""
        self.radius *= factor.astype(np.float32)
        self.height *= factor.astype(np.float32)

    @property
    def count(self) -> int:
        return int(self.exists.sum())

    def crowns(self, x: np.ndarray, y: np.ndarray) -> Crowns:
        """Crowns at ENU points ``x``, ``y`` (1-D, same length)."""
        u = (x - self.x_org) / self.cell
        v = (y - self.y_org) / self.cell
        iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        best = np.full(x.shape, np.float32(1.0))
        index = np.full(x.shape, -1, np.int64)
        bdx = np.zeros(x.shape, np.float32)
        bdy = np.zeros(x.shape, np.float32)
        for di in (-1, 0, 1):
            cy = np.clip(iv + di, 0, self.ny - 1)
            for dj in (-1, 0, 1):
                cx = np.clip(iu + dj, 0, self.nx - 1)
                ok = self.exists[cy, cx]
                r = self.radius[cy, cx] / self.cell
                dx = ((cx + self.jx[cy, cx]) - u) / r  # centre minus point, in radii
                dy = ((cy + self.jy[cy, cx]) - v) / r
                d2 = (dx * dx + dy * dy).astype(np.float32)
                better = ok & (d2 < best)
                best = np.where(better, d2, best)
                index = np.where(better, cy * self.nx + cx, index)
                bdx = np.where(better, -dx, bdx)
                bdy = np.where(better, -dy, bdy)
        cover = np.clip(1.0 - best, 0.0, 1.0).astype(np.float32)
        has = index >= 0
        height = np.zeros(x.shape, np.float32)
        height[has] = self.height.ravel()[index[has]]
        return Crowns(cover, index, bdx, bdy, height)

    def crowns_grid(self, g: Grid, mask: np.ndarray | None = None) -> tuple[Crowns, np.ndarray]:
        """Crowns at the pixel centres of ``g`` (only where ``mask``, if given) and the flat pixel indices."""
        # pixels whose lattice cell has a tree in its 3x3 neighbourhood; only those can be under a crown
        iu = np.clip(np.floor((g.xs - self.x_org) / self.cell).astype(np.int64), 0, self.nx - 1)
        iv = np.clip(np.floor((g.ys - self.y_org) / self.cell).astype(np.int64), 0, self.ny - 1)
        near = self.near[iv[:, None], iu[None, :]]
        if mask is not None:
            near &= mask
        rows, cols = np.nonzero(near)
        x = g.x0 + g.res * cols
        y = g.y0 - g.res * rows
        return self.crowns(x, y), rows * g.width + cols
