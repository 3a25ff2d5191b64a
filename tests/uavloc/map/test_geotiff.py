"""GeoTIFF DSM + orthophoto loading: synthetic UTM rasters with known geometry, the real NodeODM
survey, and one-line errors for rasters without CRS, unreadable files and missing files."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from rasterio.warp import transform as warp

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame
from uavloc.map import bilinear, load_geotiff_map

UTM = "EPSG:32615"
E0, N0, RES, SIZE = 576500.0, 5188300.0, 0.5, 400  # a 200 m square, ~1 deg east of the central meridian
FRAME = LocalFrame.from_deg(46.8418, -91.9955, 100.0)


def utm_centres(rows, cols):
    return E0 + (cols + 0.5) * RES, N0 - (rows + 0.5) * RES


def enu_xy_of_utm(e, n, h=150.0):
    lon, lat = warp(UTM, "EPSG:4326", np.ravel(e), np.ravel(n))
    return FRAME.to_enu_deg(np.asarray(lat), np.asarray(lon), np.full(np.size(e), h))


def write_pair(folder, crs=UTM, nodata=-9999.0):
    """A DSM whose ellipsoidal height is linear in the ENU position, and an RGBA orthophoto with a red marker."""
    r, c = np.mgrid[0:SIZE, 0:SIZE]
    e, n = utm_centres(r, c)
    enu = enu_xy_of_utm(e, n).reshape(SIZE, SIZE, 3)
    h = 150.0 + 0.02 * enu[..., 0] + 0.01 * enu[..., 1]
    h[:40, :40] = nodata
    profile = dict(driver="GTiff", width=SIZE, height=SIZE, transform=Affine(RES, 0, E0, 0, -RES, N0))
    with rasterio.open(
        folder / "dsm.tif", "w", count=1, dtype="float32", crs=crs, nodata=nodata, **profile
    ) as ds:
        ds.write(h.astype(np.float32), 1)
    rgba = np.zeros((4, SIZE, SIZE), np.uint8)
    rgba[:3] = 90
    rgba[3] = 255
    rgba[3, -30:, -30:] = 0  # transparent corner
    mr, mc = 30, 360  # the marker, ~90 m from the centre
    rgba[:, mr - 1 : mr + 2, mc - 1 : mc + 2] = np.array([255, 0, 0, 255], np.uint8)[:, None, None]
    with rasterio.open(folder / "ortho.tif", "w", count=4, dtype="uint8", crs=crs, **profile) as ds:
        ds.write(rgba)
        ds.colorinterp = [rasterio.enums.ColorInterp[k] for k in ("red", "green", "blue", "alpha")]
    return utm_centres(np.array(mr), np.array(mc))


def test_synthetic_utm_pair_is_resampled_exactly_onto_enu(tmp_path):
    marker_e, marker_n = write_pair(tmp_path)
    gm = load_geotiff_map(tmp_path / "dsm.tif", tmp_path / "ortho.tif", origin=FRAME)
    assert gm.frame == FRAME
    # the ENU grid's cell is the ground size of a UTM cell (scale factor k ~ 0.99967 here, and 150 m up)
    assert gm.resolution_m == pytest.approx((RES / 0.99967, RES / 0.99967), rel=1e-4)
    rng = np.random.default_rng(0)
    x_min, x_max, y_min, y_max = gm.extent()
    x = rng.uniform(-60, 60, 2000) + (x_min + x_max) / 2
    y = rng.uniform(-60, 60, 2000) + (y_min + y_max) / 2
    z = gm.height_at(x, y)
    ok = np.isfinite(z)
    assert ok.mean() > 0.95
    # heights are ENU z = h - h0 minus the Earth's curvature drop d^2 / 2R (2 mm at 150 m)
    expect = 150.0 + 0.02 * x + 0.01 * y - FRAME.h0 - (x**2 + y**2) / (2 * 6.371e6)
    assert np.abs(z[ok] - expect[ok]).max() < 5e-4  # ignoring the 0.73 deg grid convergence: ~2 cm
    # nodata corner (north-west) stays NaN, and the map extends over it with NaN
    nw = enu_xy_of_utm(*utm_centres(np.array(10), np.array(10)))[0]
    assert np.isnan(gm.height_at(nw[0], nw[1]))
    # the orthophoto marker lands where its UTM position says, to a fraction of a pixel
    xm, ym = enu_xy_of_utm(marker_e, marker_n)[0, :2]
    w = np.clip(gm.ortho[..., 0].astype(float) - gm.ortho[..., 1], 0, None)  # red excess, weighted centroid
    rr, cc = np.mgrid[0 : w.shape[0], 0 : w.shape[1]]
    r_m, c_m = (rr * w).sum() / w.sum(), (cc * w).sum() / w.sum()
    (px, py) = gm.ortho_resolution_m()
    got = np.array([x_min + (c_m + 0.5) * px, y_max - (r_m + 0.5) * py])
    assert np.hypot(*(got - [xm, ym])) < 0.1 * RES  # treating UTM as ENU: metres off
    # transparent pixels are black; opaque ones keep their colour
    se = enu_xy_of_utm(*utm_centres(np.array(SIZE - 5), np.array(SIZE - 5)))[0]
    r_se = int((y_max - se[1]) / py)
    c_se = int((se[0] - x_min) / px)
    assert np.all(gm.ortho[r_se, c_se] == 0) and np.all(
        gm.ortho[gm.ortho.shape[0] // 2, gm.ortho.shape[1] // 2] == 90
    )


def test_real_nodeodm_dsm_matches_the_raster_at_the_exact_utm_positions(shared_data):
    d = shared_data / "nodeodm_brighton"
    gm = load_geotiff_map(d / "dsm.tif", d / "odm_orthophoto.tif")
    assert gm.ortho.shape[2] == 3 and abs(gm.resolution_m[0] - 0.434) < 0.002
    assert 156.5 < np.nanmin(gm.dsm) and np.nanmax(gm.dsm) < 165.5  # h0 = 0: ENU z ~ raster height
    with rasterio.open(d / "dsm.tif") as ds:
        raw = ds.read(1).astype(np.float64)
        raw[raw == ds.nodata] = np.nan
        inv = ~ds.transform
        crs = ds.crs
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-40, 40, 3000), rng.uniform(-40, 40, 3000)
    z = gm.height_at(x, y)
    lat, lon, _ = gm.frame.from_enu_deg(np.stack([x, y, np.nan_to_num(z, nan=160.0)], -1))
    e, n = warp("EPSG:4326", crs, lon, lat)
    e, n = np.asarray(e), np.asarray(n)
    col, row = inv.a * e + inv.b * n + inv.c, inv.d * e + inv.e * n + inv.f
    ref = bilinear(raw, np.asarray(row) - 0.5, np.asarray(col) - 0.5)
    ok = np.isfinite(z) & np.isfinite(ref)
    assert ok.sum() > 1000
    err = np.abs(z[ok] - ref[ok])
    assert np.median(err) < 0.01 and np.percentile(err, 99) < 0.25  # resampling is a second bilinear pass


def test_raster_without_crs_is_refused_in_one_line(tmp_path):
    write_pair(tmp_path, crs=None)
    with pytest.raises(DataError, match="has no CRS") as exc:
        load_geotiff_map(tmp_path / "dsm.tif")
    assert "\n" not in str(exc.value) and "crs=" in str(exc.value)
    gm = load_geotiff_map(tmp_path / "dsm.tif", tmp_path / "ortho.tif", crs=UTM)  # the override works
    assert np.isfinite(gm.dsm).mean() > 0.9


def test_unreadable_and_missing_geotiffs_are_one_line_data_errors(tmp_path):
    bad = tmp_path / "dsm.tif"
    bad.write_bytes(b"this is not a tiff")
    for path in (bad, tmp_path / "missing.tif"):
        with pytest.raises(DataError, match="cannot be read as a GeoTIFF") as exc:
            load_geotiff_map(path)
        assert "\n" not in str(exc.value) and str(path) in str(exc.value)


def test_orthophoto_that_misses_the_dsm_is_refused(tmp_path):
    write_pair(tmp_path)
    far = tmp_path / "far"
    far.mkdir()
    with rasterio.open(
        far / "ortho.tif", "w", driver="GTiff", width=10, height=10, count=3, dtype="uint8", crs=UTM,
        transform=Affine(RES, 0, E0 + 5000, 0, -RES, N0),
    ) as ds:  # fmt: skip
        ds.write(np.full((3, 10, 10), 50, np.uint8))
    with pytest.raises(DataError, match="does not overlap|no valid pixel"):
        load_geotiff_map(tmp_path / "dsm.tif", far / "ortho.tif")
