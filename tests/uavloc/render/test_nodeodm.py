"""The real NodeODM survey: load DSM + orthophoto (UTM 15N), the 18 real cameras, render at each and
check the rendered depth near the image centre against a ray cast through the DSM (independent of GL)."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.map import load_geotiff_map, read_opensfm_shots
from uavloc.render import Scene


@pytest.fixture(scope="module")
def brighton(shared_data):
    d = shared_data / "nodeodm_brighton"
    gm = load_geotiff_map(d / "dsm.tif", d / "odm_orthophoto.tif")
    shots = read_opensfm_shots(d / "shots.geojson", gm.frame, d / "cameras.json")
    return gm, shots


def ray_dsm_depth(gm, T_cw, xn: np.ndarray, max_range: float = 120.0, step: float = 0.2) -> np.ndarray:
    """Camera z where the rays of normalised points ``xn [N, 2]`` first meet the bilinear DSM (NaN: none/nodata).

    March at ``step`` to bracket the first sample at or below the surface, then bisect the bracket.
    """
    R, t = T_cw[:3, :3], T_cw[:3, 3]
    c = -R.T @ t
    d = np.concatenate([xn, np.ones((len(xn), 1))], axis=1) @ R  # world direction with camera z = 1

    z_top = float(np.nanmax(gm.dsm))

    def above(s):  # height of the ray point above the DSM; NaN over nodata below the DSM's top
        p = c + s[..., None] * d.reshape((len(d),) + (1,) * (s.ndim - 1) + (3,))
        a = p[..., 2] - gm.height_at(p[..., 0], p[..., 1])
        return np.where(np.isnan(a) & (p[..., 2] > z_top), 1.0, a)

    s = np.broadcast_to(np.arange(0.0, max_range, step), (len(d), int(np.ceil(max_range / step))))
    a = above(s)
    hit = ~(a > 0)  # at/below ground, or nodata
    k = np.argmax(hit, axis=1)
    rows = np.arange(len(d))
    valid = hit[rows, k] & (k > 0) & np.isfinite(a[rows, k])
    lo, hi = s[rows, np.maximum(k - 1, 0)], s[rows, k]
    for _ in range(40):
        mid = (lo + hi) / 2
        up = above(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return np.where(valid, (lo + hi) / 2, np.nan)


def test_the_real_cameras_are_in_the_map_frame(brighton):
    gm, shots = brighton
    assert len(shots) == 18
    for s in shots:
        R, t = s.T_cw[:3, :3], s.T_cw[:3, 3]
        c = -R.T @ t
        assert np.allclose(c, gm.frame.to_enu_deg(s.lat_deg, s.lon_deg, s.alt), atol=1e-6)
        axis = R[2]  # optical axis in the world
        assert axis[2] < -0.99  # a mapping survey: within 8 deg of nadir
        h = c[2] - gm.height_at(c[0], c[1])
        assert 30 < h < 45 or np.isnan(h)  # flown ~37 m above this park


def test_rendered_depth_matches_the_dsm(renderer, brighton):
    """At the pixel nearest the principal point (or, where the DSM has no data there, the nearest
    pixel that sees the DSM) the rendered depth is within one raster cell of the ray cast; over a
    grid of pixels the two agree to centimetres and cover the same pixels."""
    gm, shots = brighton
    scene = Scene.from_geomap(gm, tile_cells=64)
    res = min(gm.resolution_m)
    at_centre = 0
    for s in shots:
        cam = s.camera.resized(400, 225)  # same field of view; its k1, k2 distortion is remapped
        out = renderer.render(scene, cam, s.T_cw, near=0.5, far=500.0)
        v, u = np.mgrid[0 : cam.height : 8, 0 : cam.width : 8]
        centre = np.array([[round(cam.cx), round(cam.cy)]])
        uv = np.concatenate([centre, np.stack([u.ravel(), v.ravel()], axis=1)]).astype(float)
        expect = ray_dsm_depth(gm, s.T_cw, cam.pixel_to_normalized(uv))
        got = out.depth[uv[:, 1].astype(int), uv[:, 0].astype(int)].astype(np.float64)
        both = np.isfinite(expect) & (got > 0)
        assert np.mean(np.isfinite(expect) == (got > 0)) > 0.98, s.name
        if both[0]:
            k = 0
            at_centre += 1
        else:
            cand = np.flatnonzero(both)
            assert len(cand), f"{s.name}: no pixel sees the DSM"
            k = cand[np.argmin(np.hypot(*(uv[cand] - centre).T))]
        err = abs(got[k] - expect[k])
        assert err < res, f"{s.name}: rendered {got[k]:.3f} m vs DSM ray {expect[k]:.3f} m at pixel {uv[k]}"
        grid_err = np.abs(got[both] - expect[both])
        assert np.median(grid_err) < 0.02 and np.percentile(grid_err, 99) < res, (s.name, grid_err.max())
    assert at_centre >= 12  # the others look at the survey's nodata border
