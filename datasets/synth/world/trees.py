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

    def _flat_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-cell crown centre (lattice units, far away when there is no tree) and 1 / radius (lattice units)."""
        iy, ix = np.mgrid[0 : self.ny, 0 : self.nx]
        far = np.float32(1e6)
        cx = np.where(self.exists, ix + self.jx, far).astype(np.float32).ravel()
        cy = np.where(self.exists, iy + self.jy, far).astype(np.float32).ravel()
        inv_r = (self.cell / self.radius).astype(np.float32).ravel()
        return cx, cy, inv_r

    def crowns(self, x: np.ndarray, y: np.ndarray, chunk: int = 1 << 20) -> Crowns:
        """Crowns at ENU points ``x``, ``y`` (1-D, same length): the tree whose crown, in radii, is nearest."""
        tables = self._flat_tables()
        parts = [self._crowns(x[k : k + chunk], y[k : k + chunk], tables) for k in range(0, len(x), chunk)]
        if not parts:
            parts = [self._crowns(x, y, tables)]
        return Crowns(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("cover", "index", "dx", "dy", "height")
            )
        )

    def _crowns(self, x: np.ndarray, y: np.ndarray, tables) -> Crowns:
        tcx, tcy, tinv = tables
        u = ((x - self.x_org) / self.cell).astype(np.float32)
        v = ((y - self.y_org) / self.cell).astype(np.float32)
        iu = np.clip(np.floor(u).astype(np.int64), 1, self.nx - 2)
        iv = np.clip(np.floor(v).astype(np.int64), 1, self.ny - 2)
        base = iv * self.nx + iu
        offsets = np.array([di * self.nx + dj for di in (-1, 0, 1) for dj in (-1, 0, 1)], np.int64)
        cells = base[None, :] + offsets[:, None]  # [9, n]
        inv = tinv[cells]
        dx = (u[None, :] - tcx[cells]) * inv  # point minus centre, in radii
        dy = (v[None, :] - tcy[cells]) * inv
        d2 = dx * dx + dy * dy
        k = np.argmin(d2, axis=0)
        cols = np.arange(len(u))
        best = d2[k, cols]
        has = best < 1.0
        index = np.where(has, cells[k, cols], -1)
        cover = np.where(has, 1.0 - best, 0.0).astype(np.float32)
        height = np.where(has, self.height.ravel()[np.maximum(index, 0)], 0.0).astype(np.float32)
        return Crowns(cover, index, dx[k, cols], dy[k, cols], height)

    def crowns_grid(self, g: Grid, mask: np.ndarray | None = None) -> tuple[Crowns, np.ndarray]:
        """Crowns on ``g``: (per covered pixel Crowns, flat pixel indices), optionally only inside ``mask``.

        Each tree stamps its disc onto the grid (vectorised over trees, one pass per stamp offset) and
        every pixel keeps the tree it is nearest to in crown radii - the same rule as `crowns`, at the
        cost of the covered pixels only.
        """
        live = np.flatnonzero(self.exists.ravel())
        iy, ix = np.divmod(live, self.nx)
        tx = self.x_org + (ix + self.jx.ravel()[live]) * self.cell
        ty = self.y_org + (iy + self.jy.ravel()[live]) * self.cell
        rad = self.radius.ravel()[live]
        pc = (tx - g.x0) / g.res
        pr = (g.y0 - ty) / g.res
        R = int(np.ceil(rad.max() / g.res)) + 1 if len(live) else 0
        keep = (pc > -R) & (pc < g.width + R) & (pr > -R) & (pr < g.height + R)
        live, pc, pr, rad = live[keep], pc[keep], pr[keep], rad[keep]
        n_px = g.width * g.height
        key = np.full(n_px, np.iinfo(np.int64).max, np.int64)
        c0, r0 = np.round(pc).astype(np.int64), np.round(pr).astype(np.int64)
        inv_r2 = (g.res / rad) ** 2
        order = np.arange(len(live), dtype=np.int64)
        for dr in range(-R, R + 1):
            rr = r0 + dr
            okr = (rr >= 0) & (rr < g.height)
            for dc in range(-R, R + 1):
                cc = c0 + dc
                d2 = ((cc - pc) ** 2 + (rr - pr) ** 2) * inv_r2
                ok = okr & (cc >= 0) & (cc < g.width) & (d2 < 1.0)
                if not ok.any():
                    continue
                q = (d2[ok] * (1 << 24)).astype(np.int64) << 32 | order[ok]
                np.minimum.at(key, rr[ok] * g.width + cc[ok], q)
        flat = np.flatnonzero(key != np.iinfo(np.int64).max)
        if mask is not None:
            flat = flat[mask.ravel()[flat]]
        k = key[flat]
        tree = (k & 0xFFFFFFFF).astype(np.int64)
        rows, cols = np.divmod(flat, g.width)
        dx = ((cols - pc[tree]) * g.res / rad[tree]).astype(np.float32)
        dy = ((pr[tree] - rows) * g.res / rad[tree]).astype(np.float32)  # north-positive
        d2 = dx * dx + dy * dy
        index = live[tree]
        cover = np.clip(1.0 - d2, 0.0, 1.0).astype(np.float32)
        return Crowns(cover, index, dx, dy, self.height.ravel()[index].astype(np.float32)), flat
