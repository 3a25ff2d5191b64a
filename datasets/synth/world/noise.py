"""World-space value noise and fBm: one seeded lattice per octave, sampled on any grid or at any points.

A field is fixed by (seed, cell size, extent), not by the raster it is drawn on, so the DSM and the
orthophoto (different resolutions) see the same hills, forests and field colours. Sampling a grid
is two sparse Catmull-Rom interpolation matrices (4 weights per row), ``Wy @ L @ Wx^T``: about
8 multiply-adds per output pixel whatever the octave, so a 4096^2 octave takes a fraction of a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .grid import Grid


def _catmull_rom(t: np.ndarray) -> np.ndarray:
    """Weights ``...x4`` of the lattice points ``i-1, i, i+1, i+2`` at fraction ``t`` in [0, 1)."""
    t2, t3 = t * t, t * t * t
    return 0.5 * np.stack([-t3 + 2 * t2 - t, 3 * t3 - 5 * t2 + 2, -3 * t3 + 4 * t2 + t, t3 - t2], axis=-1)


def _interp_matrix(u: np.ndarray, n: int) -> sp.csr_matrix:
    """Sparse ``len(u) x n`` matrix interpolating lattice values at lattice coordinates ``u``."""
    i = np.floor(u).astype(np.int64)
    w = _catmull_rom(u - i).astype(np.float32)
    cols = np.clip(i[:, None] + np.arange(-1, 3), 0, n - 1)
    rows = np.repeat(np.arange(len(u)), 4)
    return sp.csr_matrix((w.ravel(), (rows, cols.ravel())), shape=(len(u), n))


@dataclass(frozen=True)
class Extent:
    """World rectangle ``[x_min, x_max] x [y_min, y_max]`` (ENU metres) that fields must cover."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float


class ValueNoise:
    """Smooth random field in about [-1, 1] with features ``cell_m`` apart, over ``extent`` (+ margin)."""

    def __init__(self, seed: int | np.random.SeedSequence | list[int], cell_m: float, extent: Extent):
        self.cell = float(cell_m)
        self.x_org = extent.x_min - 2 * self.cell
        self.y_org = extent.y_min - 2 * self.cell
        nx = int(np.ceil((extent.x_max - self.x_org) / self.cell)) + 4
        ny = int(np.ceil((extent.y_max - self.y_org) / self.cell)) + 4
        rng = np.random.default_rng(seed)
        self.lattice = rng.uniform(-1.0, 1.0, size=(ny, nx)).astype(np.float32)  # [iy, ix]

    def grid(self, g: Grid) -> np.ndarray:
        """Field on every pixel centre of ``g`` -> float32 ``[H, W]``."""
        ny, nx = self.lattice.shape
        Wx = _interp_matrix((g.xs - self.x_org) / self.cell, nx)
        Wy = _interp_matrix((g.ys - self.y_org) / self.cell, ny)
        along_x = np.ascontiguousarray(np.asarray(Wx @ self.lattice.T).T)  # [ny, W], small transpose
        return np.asarray(Wy @ along_x, dtype=np.float32)  # [H, W], C-contiguous

    def points(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Field at ENU points (``x``, ``y`` same shape) -> float64 of that shape."""
        ny, nx = self.lattice.shape
        u, v = (
            (np.asarray(x, float) - self.x_org) / self.cell,
            (np.asarray(y, float) - self.y_org) / self.cell,
        )
        iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        wu, wv = _catmull_rom(u - iu), _catmull_rom(v - iv)
        out = np.zeros(u.shape)
        for a in range(4):
            rows = np.clip(iv + a - 1, 0, ny - 1)
            for b in range(4):
                cols = np.clip(iu + b - 1, 0, nx - 1)
                out += wv[..., a] * wu[..., b] * self.lattice[rows, cols]
        return out


class FBm:
    """Fractal sum of value-noise octaves: cells ``cell_m / lacunarity^k``, weights ``gain^k``, normalised.

    Octaves whose cells are smaller than ``min_cell_factor`` pixels of the grid being sampled are
    left out (they would only alias); the normalisation keeps the variance comparable.
    """

    def __init__(
        self,
        seed: np.random.SeedSequence,
        cell_m: float,
        extent: Extent,
        octaves: int = 5,
        gain: float = 0.5,
        lacunarity: float = 2.0,
        min_cell_factor: float = 1.5,
    ):
        seeds = seed.spawn(octaves)
        self.octaves = [ValueNoise(s, cell_m / lacunarity**k, extent) for k, s in enumerate(seeds)]
        self.weights = [gain**k for k in range(octaves)]
        self.min_cell_factor = min_cell_factor

    def grid(self, g: Grid) -> np.ndarray:
        out = np.zeros(g.shape, np.float32)
        total = 0.0
        for noise, w in zip(self.octaves, self.weights):
            if noise.cell < self.min_cell_factor * g.res:
                break
            out += np.float32(w) * noise.grid(g)
            total += w
        return out / np.float32(max(total, 1e-9))

    def points(self, x: np.ndarray, y: np.ndarray, res: float = 0.0) -> np.ndarray:
        out, total = 0.0, 0.0
        for noise, w in zip(self.octaves, self.weights):
            if noise.cell < self.min_cell_factor * res:
                break
            out = out + w * noise.points(x, y)
            total += w
        return out / max(total, 1e-9)


def hash01(*keys: np.ndarray, seed: int = 0) -> np.ndarray:
    """Deterministic pseudo-random numbers in [0, 1) from integer keys (vectorised; for per-cell choices)."""
    h = np.uint64((int(seed) * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) % (1 << 64))
    with np.errstate(over="ignore"):
        for k in keys:
            h = h ^ (np.asarray(k).astype(np.int64).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15))
            h = h * np.uint64(0xBF58476D1CE4E5B9)
            h = h ^ (h >> np.uint64(31))
            h = h * np.uint64(0x94D049BB133111EB)
            h = h ^ (h >> np.uint64(29))
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)
