"""Read a DSM + orthophoto GeoTIFF pair (any CRS) into a GeoMap on an ENU-aligned grid, with rasterio.

Why resample: a projected grid (UTM, a national grid) is not aligned with a local ENU frame (grid
convergence: 0.73 deg for the NodeODM survey in UTM 15N, 1 deg east of the central meridian) and its
metres are scaled (UTM k = 0.9996..1.0004). The DSM is therefore resampled onto an ENU-aligned grid
of the source's ground resolution: every output cell centre is mapped exactly (ENU -> WGS84 -> source
CRS, rasterio/PROJ) to a fractional source pixel, the source is sampled bilinearly there (any NaN
neighbour gives NaN), and the height is converted to ENU z; the position depends slightly on the
height (Earth curvature), so this is iterated twice. The orthophoto is resampled the same way (with
the mapping computed exactly every 8 output pixels and interpolated in between, error < 1e-3 px) at
its own ground resolution over the DSM's footprint; fully transparent pixels become black.

Heights: raster values are taken as heights in metres above the WGS84 ellipsoid, plus
``height_offset_m``. OpenDroneMap writes heights in the datum of the images' GPS altitudes and the
same datum is used for its camera positions, so both stay consistent with offset 0. For an
orthometric (geoid/MSL) DSM pass the geoid undulation N as ``height_offset_m`` (h = H + N); no geoid
model is applied here.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError, InputError
from ..geometry import LocalFrame
from .geomap import GeoMap
from .interp import bilinear

__all__ = ["load_geotiff_map"]

log = logging.getLogger(__name__)
_WGS84 = "EPSG:4326"
_ORTHO_NODE_STEP = 8


def _open(path: Path, what: str):
    import rasterio
    from rasterio.errors import RasterioIOError

    try:
        return rasterio.open(path)
    except RasterioIOError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(
            f"{what} {path}: cannot be read as a GeoTIFF ({msg}); check the path and the file"
        ) from None


def _crs_of(ds, path: Path, what: str, crs):
    from rasterio.crs import CRS

    if crs is not None:
        try:
            return CRS.from_user_input(crs)
        except Exception as exc:  # rasterio raises CRSError (a ValueError) or others for junk
            raise InputError(
                f"crs={crs!r} is not a CRS rasterio understands ({exc}); use e.g. 'EPSG:32615'"
            ) from None
    if ds.crs is None:
        raise DataError(
            f"{what} {path}: has no CRS; assign one (gdal_edit.py -a_srs EPSG:<code> {path.name}) or pass crs='EPSG:<code>'"
        )
    return ds.crs


def _to_lonlat(src_crs, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from rasterio.warp import transform

    lon, lat = transform(src_crs, _WGS84, x.ravel(), y.ravel())
    return np.asarray(lon).reshape(x.shape), np.asarray(lat).reshape(x.shape)


def _from_lonlat(dst_crs, lon: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from rasterio.warp import transform

    x, y = transform(_WGS84, dst_crs, lon.ravel(), lat.ravel())
    return np.asarray(x).reshape(lon.shape), np.asarray(y).reshape(lon.shape)


def _pixel_centres(affine, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b, c, d, e, f = affine.a, affine.b, affine.c, affine.d, affine.e, affine.f
    u, v = cols + 0.5, rows + 0.5
    return a * u + b * v + c, d * u + e * v + f


def _to_pixel(affine, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Source CRS coordinates -> fractional (row, col) in pixel-centre units."""
    inv = ~affine
    col = inv.a * x + inv.b * y + inv.c - 0.5
    row = inv.d * x + inv.e * y + inv.f - 0.5
    return row, col


def _enu_of_pixels(ds, crs, frame: LocalFrame, rows, cols, h: float) -> np.ndarray:
    x, y = _pixel_centres(ds.transform, np.asarray(rows, float), np.asarray(cols, float))
    lon, lat = _to_lonlat(crs, x, y)
    return frame.to_enu_deg(lat, lon, np.full(lat.shape, h))


def _ground_resolution(ds, crs, frame: LocalFrame, h: float) -> tuple[float, float]:
    """Ground size (m) of one source pixel along its columns and rows, at the raster centre."""
    r, c = ds.height / 2, ds.width / 2
    p = _enu_of_pixels(ds, crs, frame, [r, r, r + 1], [c, c + 1, c], h)
    return float(np.linalg.norm(p[1] - p[0])), float(np.linalg.norm(p[2] - p[0]))


def _read_dsm(ds, path: Path) -> np.ndarray:
    if ds.count < 1:
        raise DataError(f"DSM {path}: has no band")
    z = ds.read(1, masked=True)
    if not np.issubdtype(z.dtype, np.number):
        raise DataError(f"DSM {path}: band 1 is {z.dtype}, expected numeric heights in metres")
    out = np.ma.filled(z.astype(np.float64), np.nan)
    out[~np.isfinite(out)] = np.nan
    if not np.any(np.isfinite(out)):
        raise DataError(f"DSM {path}: every cell is nodata (nodata={ds.nodata}); check the file")
    return out


def load_geotiff_map(
    dsm_path: str | Path,
    ortho_path: str | Path | None = None,
    origin: LocalFrame | None = None,
    *,
    crs: str | None = None,
    height_offset_m: float = 0.0,
    resolution_m: float | tuple[float, float] | None = None,
    ortho_resolution_m: float | None = None,
    name: str = "",
) -> GeoMap:
    """DSM (+ orthophoto) GeoTIFFs -> GeoMap on an ENU grid anchored at ``origin``.

    ``origin`` defaults to the DSM footprint's centre at ellipsoidal height 0 (so ENU z is close to
    the ellipsoidal height). ``crs`` overrides a missing/wrong CRS of both files. ``resolution_m``
    defaults to the DSM's ground pixel size, ``ortho_resolution_m`` to the orthophoto's. Without an
    orthophoto the map gets a grey one.
    """
    dsm_path = Path(dsm_path)
    if not math.isfinite(float(height_offset_m)):
        raise InputError(f"height_offset_m must be finite metres, got {height_offset_m!r}")
    with _open(dsm_path, "DSM") as ds:
        src_crs = _crs_of(ds, dsm_path, "DSM", crs)
        wkt = src_crs.to_wkt().upper()
        if ("VERTCRS" in wkt or "VERT_CS" in wkt) and height_offset_m == 0.0:
            log.warning(
                "DSM %s: CRS has a vertical datum; heights are used as ellipsoidal (pass height_offset_m)",
                dsm_path,
            )
        raw = _read_dsm(ds, dsm_path) + float(height_offset_m)
        h_med = float(np.nanmedian(raw))
        if origin is None:
            x, y = _pixel_centres(
                ds.transform, np.array([(ds.height - 1) / 2]), np.array([(ds.width - 1) / 2])
            )
            lon, lat = _to_lonlat(src_crs, x, y)
            origin = LocalFrame.from_deg(float(lat[0]), float(lon[0]), 0.0)
        elif not isinstance(origin, LocalFrame):
            raise InputError(
                f"origin must be a uavloc.geometry.LocalFrame or None, got {type(origin).__name__}"
            )
        frame = origin
        if resolution_m is None:
            dx, dy = _ground_resolution(ds, src_crs, frame, h_med)
        else:
            dx, dy = (resolution_m, resolution_m) if np.isscalar(resolution_m) else resolution_m
        # ENU bounding box of the source cell centres (its border is enough: the mapping is smooth).
        H, W = ds.height, ds.width
        br = np.concatenate([np.zeros(W), np.full(W, H - 1), np.arange(H), np.arange(H)])
        bc = np.concatenate([np.arange(W), np.arange(W), np.zeros(H), np.full(H, W - 1)])
        border = _enu_of_pixels(ds, src_crs, frame, br, bc, h_med)
        x_min, y_min = border[:, :2].min(axis=0)
        x_max, y_max = border[:, :2].max(axis=0)
        nW = int(math.floor((x_max - x_min) / dx + 1e-9)) + 1
        nH = int(math.floor((y_max - y_min) / dy + 1e-9)) + 1
        x0, y0 = float(x_min), float(y_max)
        gx, gy = np.meshgrid(x0 + np.arange(nW) * dx, y0 - np.arange(nH) * dy)
        z = np.full(gx.shape, h_med - frame.h0)
        for _ in range(2):  # ENU -> geodetic depends (weakly) on the height we are looking up
            lat, lon, _ = frame.from_enu_deg(np.stack([gx, gy, z], axis=-1))
            sx, sy = _from_lonlat(src_crs, lon, lat)
            row, col = _to_pixel(ds.transform, sx, sy)
            h = bilinear(raw, row, col)
            z_new = frame.to_enu_deg(lat, lon, np.where(np.isfinite(h), h, h_med))[..., 2]
            z = np.where(np.isfinite(h), z_new, z)
        dsm = np.where(np.isfinite(h), z, np.nan).astype(np.float32)
    gm = GeoMap.from_arrays(frame, dsm, x0, y0, (dx, dy), ortho=None, name=name or dsm_path.stem)
    if ortho_path is not None:
        gm.ortho = _load_ortho(Path(ortho_path), gm, crs, ortho_resolution_m)
    return gm


def _load_ortho(path: Path, gm: GeoMap, crs, resolution: float | None) -> np.ndarray:
    with _open(path, "orthophoto") as ds:
        src_crs = _crs_of(ds, path, "orthophoto", crs)
        if ds.count not in (1, 3, 4) or ds.dtypes[0] != "uint8":
            raise DataError(
                f"orthophoto {path}: has {ds.count} bands of {ds.dtypes[0]}; expected 8-bit grey, RGB or RGBA "
                "(convert with gdal_translate -ot Byte -scale)"
            )
        z_med = float(np.nanmedian(gm.dsm))
        if resolution is None:
            res = min(_ground_resolution(ds, src_crs, gm.frame, z_med + gm.frame.h0))
        else:
            res = float(resolution)
        x_min, x_max, y_min, y_max = gm.extent()
        Wo = max(2, round((x_max - x_min) / res))
        Ho = max(2, round((y_max - y_min) / res))
        # Exact mapping on a node grid every _ORTHO_NODE_STEP output pixels, bilinear in between.
        s = _ORTHO_NODE_STEP
        nr, nc = np.arange(0, Ho + s, s, dtype=float), np.arange(0, Wo + s, s, dtype=float)
        pr, pc = np.meshgrid(nr, nc, indexing="ij")
        px = x_min + (pc + 0.5) * (x_max - x_min) / Wo
        py = y_max - (pr + 0.5) * (y_max - y_min) / Ho
        pz = gm.height_at(px, py)
        pz = np.where(np.isfinite(pz), pz, z_med)
        lat, lon, _ = gm.frame.from_enu_deg(np.stack([px, py, pz], axis=-1))
        sx, sy = _from_lonlat(src_crs, lon, lat)
        node_row, node_col = _to_pixel(ds.transform, sx, sy)
        rr, cc = np.meshgrid(np.arange(Ho) / s, np.arange(Wo) / s, indexing="ij")
        row, col = bilinear(node_row, rr, cc), bilinear(node_col, rr, cc)
        # Read only the source window we need.
        from rasterio.windows import Window

        r_lo = int(max(0, math.floor(row.min()) - 1))
        c_lo = int(max(0, math.floor(col.min()) - 1))
        r_hi = int(min(ds.height, math.ceil(row.max()) + 2))
        c_hi = int(min(ds.width, math.ceil(col.max()) + 2))
        if r_hi <= r_lo or c_hi <= c_lo:
            raise DataError(
                f"orthophoto {path}: does not overlap the DSM footprint; check that they are a pair"
            )
        win = Window(c_lo, r_lo, c_hi - c_lo, r_hi - r_lo)
        bands = ds.read(window=win)
        alpha_idx = [i for i, ci in enumerate(ds.colorinterp) if ci.name == "alpha"]
        if alpha_idx:
            alpha = bands[alpha_idx[0]]
            colour = [b for i, b in enumerate(bands) if i != alpha_idx[0]]
        else:
            alpha = ds.read_masks(1, window=win)
            colour = list(bands)
        rgb = np.stack(colour[:3] if len(colour) >= 3 else colour * 3, axis=-1)
    mx = (col - c_lo).astype(np.float32)
    my = (row - r_lo).astype(np.float32)
    out = cv2.remap(np.ascontiguousarray(rgb), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    a = cv2.remap(np.ascontiguousarray(alpha), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    out[a == 0] = 0
    if cv2.countNonZero(a) == 0:
        raise DataError(
            f"orthophoto {path}: no valid pixel inside the DSM footprint; check that they are a pair"
        )
    return out
