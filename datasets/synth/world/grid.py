"""A north-up raster grid in the region's ENU frame, and drawing of world-space vectors onto it.

Row 0 is the northern edge and rows grow southwards; ``(x0, y0)`` is the ENU position of the
centre of pixel (row 0, col 0), as in `uavloc.map.GeoMap`. The DSM and the orthophoto are two
grids over the same extent, so everything is drawn from world-space vectors (polylines, polygons)
or evaluated from world-space fields, and the two always agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_SHIFT = 4  # cv2 drawing with 4 fractional bits: sub-pixel vertex positions


@dataclass(frozen=True)
class Grid:
    """``height x width`` pixels of ``res`` metres, pixel (0, 0) centred at ENU ``(x0, y0)``."""

    x0: float
    y0: float
    res: float
    width: int
    height: int

    @classmethod
    def covering(cls, x_min: float, y_min: float, x_max: float, y_max: float, res: float) -> Grid:
        """The grid whose pixels tile ``[x_min, x_max] x [y_min, y_max]`` exactly (size rounded)."""
        width = max(1, int(round((x_max - x_min) / res)))
        height = max(1, int(round((y_max - y_min) / res)))
        return cls(x_min + 0.5 * res, y_max - 0.5 * res, res, width, height)

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    @property
    def xs(self) -> np.ndarray:
        """ENU x of each column centre ``[W]``."""
        return self.x0 + self.res * np.arange(self.width)

    @property
    def ys(self) -> np.ndarray:
        """ENU y of each row centre ``[H]`` (decreasing)."""
        return self.y0 - self.res * np.arange(self.height)

    def to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """ENU ``...x2`` -> fractional (col, row) ``...x2``."""
        xy = np.asarray(xy, float)
        return np.stack([(xy[..., 0] - self.x0) / self.res, (self.y0 - xy[..., 1]) / self.res], axis=-1)

    def sample(self, raster: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Bilinear sample of a raster on this grid at ENU points ``...x2`` (clamped at the edges)."""
        cr = self.to_pixel(xy)
        c = np.clip(cr[..., 0], 0, self.width - 1.000001)
        r = np.clip(cr[..., 1], 0, self.height - 1.000001)
        c0, r0 = np.floor(c).astype(int), np.floor(r).astype(int)
        fc, fr = c - c0, r - r0
        top = raster[r0, c0] * (1 - fc) + raster[r0, c0 + 1] * fc
        bottom = raster[r0 + 1, c0] * (1 - fc) + raster[r0 + 1, c0 + 1] * fc
        return top * (1 - fr) + bottom * fr

    def resample(self, raster: np.ndarray, src: Grid) -> np.ndarray:
        """Bilinear resampling of ``raster`` (on grid ``src``) onto this grid's pixel centres (edges clamped).

        Separable sparse interpolation (two weights per output row/column), so it costs a few
        multiply-adds per output pixel whatever the scale.
        """
        import scipy.sparse as sp

        def weights(coord: np.ndarray, n: int) -> sp.csr_matrix:
            c = np.clip(coord, 0.0, n - 1.0)
            i0 = np.minimum(np.floor(c).astype(np.int64), max(n - 2, 0))
            f = (c - i0).astype(np.float32)
            rows = np.repeat(np.arange(len(c)), 2)
            cols = np.stack([i0, np.minimum(i0 + 1, n - 1)], 1).ravel()
            w = np.stack([1 - f, f], 1).ravel()
            return sp.csr_matrix((w, (rows, cols)), shape=(len(c), n))

        Wx = weights((self.xs - src.x0) / src.res, src.width)
        Wy = weights((src.y0 - self.ys) / src.res, src.height)
        along_x = np.ascontiguousarray(np.asarray(Wx @ raster.astype(np.float32).T).T)  # [src H, W]
        return np.asarray(Wy @ along_x, dtype=np.float32)

    def _fixed(self, xy: np.ndarray) -> np.ndarray:
        return np.round(self.to_pixel(xy) * (1 << _SHIFT)).astype(np.int32)

    def draw_polylines(
        self, img: np.ndarray, lines: list[np.ndarray], width_m: float | list[float], value: float
    ) -> np.ndarray:
        """Draw ENU polylines (each ``Nx2``) ``width_m`` wide with ``value`` onto ``img`` (in place)."""
        widths = [width_m] * len(lines) if np.isscalar(width_m) else list(width_m)
        for line, w in zip(lines, widths):
            if len(line) < 2:
                continue
            thick = max(1, int(round(w / self.res)))
            cv2.polylines(img, [self._fixed(line)], False, value, thick, cv2.LINE_8, _SHIFT)
        return img

    def fill_polygons(
        self, img: np.ndarray, polys: list[np.ndarray], value: float | list[float]
    ) -> np.ndarray:
        """Fill ENU polygons (each ``Nx2``) with ``value`` (one, or one per polygon) onto ``img`` (in place)."""
        if np.isscalar(value):
            if polys:
                cv2.fillPoly(img, [self._fixed(p) for p in polys], value, cv2.LINE_8, _SHIFT)
            return img
        for p, v in zip(polys, value):
            cv2.fillPoly(img, [self._fixed(p)], float(v), cv2.LINE_8, _SHIFT)
        return img

    def distance_to(self, mask: np.ndarray) -> np.ndarray:
        """Distance in metres from every pixel to the nearest non-zero pixel of ``mask``."""
        if not mask.any():
            return np.full(self.shape, np.float32(1e9))
        d = cv2.distanceTransform((mask == 0).astype(np.uint8), cv2.DIST_L2, 5)
        return d * np.float32(self.res)
