"""``GeoMap``: a georeferenced map (DSM + orthophoto + optional true-3D meshes) in a local ENU frame.

Grid convention: ``dsm[row, col]`` is the height at ENU ``(x0 + col * dx, y0 - row * dy)``, the
CENTRE of that cell (rows grow southwards, columns eastwards, the grid axes are ENU-aligned).
Heights are ENU ``z`` of ``frame`` (metres up from the origin's ellipsoidal height ``h0``; NaN is
nodata). The orthophoto covers exactly the cells' outer edges, ``extent()``, at any resolution, its
row 0 at the north edge. The terrain surface between cell centres is bilinear.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import LocalFrame
from .interp import bilinear
from .mesh import TexturedMesh

__all__ = ["GeoMap"]


def _pos(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be a finite positive number of metres, got {value!r}")
    return v


def _finite(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v):
        raise InputError(f"{name} must be a finite ENU coordinate in metres, got {value!r}")
    return v


@dataclass(eq=False)
class GeoMap:
    """DSM ``float32 [H, W]`` + ``ortho uint8 [Ho, Wo, 3]`` on an ENU grid, plus ``meshes``.

    ``render_dsm`` False marks a DSM that only serves height look-ups (e.g. rasterised from a mesh
    that is itself drawn), so ``Scene.from_geomap`` draws the meshes alone.
    """

    frame: LocalFrame
    dsm: np.ndarray
    x0: float
    y0: float
    resolution_m: tuple[float, float]
    ortho: np.ndarray
    meshes: list[TexturedMesh] = field(default_factory=list)
    render_dsm: bool = True
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.frame, LocalFrame):
            raise InputError(f"frame must be a uavloc.geometry.LocalFrame, got {type(self.frame).__name__}")
        dsm = np.asarray(self.dsm)
        if dsm.ndim != 2 or min(dsm.shape) < 2 or not np.issubdtype(dsm.dtype, np.floating):
            raise InputError(f"dsm must be a float [H>=2, W>=2] height raster, got {dsm.dtype} {dsm.shape}")
        self.dsm = np.ascontiguousarray(dsm, dtype=np.float32)
        if np.any(np.isinf(self.dsm)):
            raise InputError("dsm holds inf; mark nodata cells as NaN")
        if not np.any(np.isfinite(self.dsm)):
            raise InputError("dsm has no valid cell (all NaN); check the nodata value of the source raster")
        self.x0, self.y0 = _finite(self.x0, "x0"), _finite(self.y0, "y0")
        try:
            dx, dy = self.resolution_m
        except (TypeError, ValueError):
            raise InputError(f"resolution_m must be (dx, dy) in metres, got {self.resolution_m!r}") from None
        self.resolution_m = (_pos(dx, "resolution_m[0] (dx)"), _pos(dy, "resolution_m[1] (dy)"))
        ortho = np.asarray(self.ortho)
        if ortho.ndim == 3 and ortho.shape[2] == 4:
            ortho = ortho[..., :3]
        if ortho.ndim != 3 or ortho.shape[2] != 3 or ortho.dtype != np.uint8:
            raise InputError(f"ortho must be uint8 RGB [Ho, Wo, 3], got {ortho.dtype} {ortho.shape}")
        self.ortho = np.ascontiguousarray(ortho)
        self.meshes = list(self.meshes)
        for i, m in enumerate(self.meshes):
            if not isinstance(m, TexturedMesh):
                raise InputError(f"meshes[{i}] must be a uavloc.map.TexturedMesh, got {type(m).__name__}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        frame: LocalFrame,
        dsm: np.ndarray,
        x0: float,
        y0: float,
        resolution_m: float | tuple[float, float],
        ortho: np.ndarray | None = None,
        meshes: Sequence[TexturedMesh] = (),
        nodata: float | None = None,
        name: str = "",
    ) -> GeoMap:
        """Build from arrays: ``nodata`` cells become NaN, a scalar resolution means square cells,
        ``ortho=None`` gives a mid-grey orthophoto, a grey ``[Ho, Wo]`` ortho is expanded to RGB."""
        dsm = np.array(dsm, dtype=np.float32)
        if nodata is not None:
            dsm[dsm == np.float32(nodata)] = np.nan
        if np.isscalar(resolution_m):
            resolution_m = (resolution_m, resolution_m)
        if ortho is None:
            ortho = np.full(dsm.shape + (3,), 128, np.uint8)
        ortho = np.asarray(ortho)
        if ortho.ndim == 2:
            ortho = np.repeat(ortho[..., None], 3, axis=2)
        return cls(frame, dsm, x0, y0, tuple(resolution_m), ortho, list(meshes), name=name)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the DSM."""
        return self.dsm.shape

    def xy_to_rc(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ENU ``x, y`` -> fractional DSM ``(row, col)`` in cell-centre units."""
        dx, dy = self.resolution_m
        return (self.y0 - np.asarray(y, np.float64)) / dy, (np.asarray(x, np.float64) - self.x0) / dx

    def rc_to_xy(self, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fractional DSM ``(row, col)`` -> ENU ``x, y``."""
        dx, dy = self.resolution_m
        return self.x0 + np.asarray(c, np.float64) * dx, self.y0 - np.asarray(r, np.float64) * dy

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear DSM height (ENU z, m) at broadcast ENU ``x, y``; NaN outside the cell centres / at nodata."""
        r, c = self.xy_to_rc(x, y)
        return bilinear(self.dsm, r, c)

    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the cells' outer edges (= the orthophoto's footprint).

        In the order of matplotlib's ``imshow(ortho, extent=...)``.
        """
        (H, W), (dx, dy) = self.shape, self.resolution_m
        return (self.x0 - dx / 2, self.x0 + (W - 0.5) * dx, self.y0 - (H - 0.5) * dy, self.y0 + dy / 2)

    def height_range(self) -> tuple[float, float]:
        """``(z_min, z_max)`` over valid DSM cells and all meshes."""
        lo, hi = float(np.nanmin(self.dsm)), float(np.nanmax(self.dsm))
        for m in self.meshes:
            mlo, mhi = m.bounds()
            lo, hi = min(lo, float(mlo[2])), max(hi, float(mhi[2]))
        return lo, hi

    def ortho_resolution_m(self) -> tuple[float, float]:
        """Ground size ``(dx, dy)`` of one orthophoto pixel."""
        x_min, x_max, y_min, y_max = self.extent()
        Ho, Wo = self.ortho.shape[:2]
        return (x_max - x_min) / Wo, (y_max - y_min) / Ho

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly manifest (metadata only; arrays are written by :meth:`save`)."""
        from .storage import geomap_manifest

        return geomap_manifest(self)

    def save(self, folder: str | Path) -> Path:
        """Write ``manifest.json`` + ``.npy``/``.npz`` files into ``folder`` (each file atomically)."""
        from .storage import save_geomap

        return save_geomap(self, folder)

    @classmethod
    def load(cls, folder: str | Path) -> GeoMap:
        """Read a folder written by :meth:`save`; refuses a missing/foreign manifest with a one-line error."""
        from .storage import load_geomap

        return load_geomap(folder)
