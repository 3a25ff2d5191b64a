"""uavloc.geometry.geodesy against pymap3d, all over the globe from -1 km to +100 km."""

from __future__ import annotations

import json

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavloc.geometry import geodesy as geo

SETTINGS = settings(max_examples=80, deadline=None)


def globe_points(n: int = 20000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform on the sphere, plus the poles, the equator and the antimeridian; h in [-1 km, 100 km]."""
    rng = np.random.default_rng(seed)
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    h = rng.uniform(-1000.0, 100000.0, n)
    lat[:8], lat[8:16], lat[16:24] = np.pi / 2, -np.pi / 2, 0.0
    lat[24:32] = np.pi / 2 - 1e-9
    lon[32:40] = np.pi
    h[40:44], h[44:48] = -1000.0, 100000.0
    return lat, lon, h


def lon_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (a - b))))


def test_geodetic_to_ecef_vs_pymap3d():
    lat, lon, h = globe_points()
    ref = np.stack(pymap3d.geodetic2ecef(lat, lon, h, deg=False), axis=-1)
    np.testing.assert_allclose(geo.geodetic_to_ecef(lat, lon, h), ref, atol=1e-6, rtol=0)


def test_ecef_to_geodetic_recovers_the_input_and_matches_pymap3d():
    lat, lon, h = globe_points(seed=1)
    xyz = geo.geodetic_to_ecef(lat, lon, h)
    lat2, lon2, h2 = geo.ecef_to_geodetic(xyz)
    assert np.abs(lat2 - lat).max() < 1e-12
    off_axis = np.abs(lat) < np.pi / 2 - 1e-6  # longitude is undefined on the polar axis
    assert lon_diff(lon2, lon)[off_axis].max() < 1e-12
    assert np.abs(h2 - h).max() < 1e-6
    ref_lat, ref_lon, ref_h = pymap3d.ecef2geodetic(*xyz.T, deg=False)
    assert np.abs(lat2 - ref_lat).max() < 1e-12
    assert lon_diff(lon2, ref_lon)[off_axis].max() < 1e-12
    assert np.abs(h2 - ref_h).max() < 1e-6


def test_poles_exactly():
    for sign in (1.0, -1.0):
        xyz = np.array([0.0, 0.0, sign * (geo.WGS84_B + 500.0)])
        lat, lon, h = geo.ecef_to_geodetic(xyz)
        assert lat == pytest.approx(sign * np.pi / 2, abs=1e-15)
        assert h == pytest.approx(500.0, abs=1e-8)


def test_enu_vs_pymap3d():
    lat, lon, h = globe_points(5000, 2)
    rng = np.random.default_rng(3)
    # targets within ~50 km of each origin
    lat_t = np.clip(lat + rng.normal(scale=3e-3, size=lat.size), -np.pi / 2, np.pi / 2)
    lon_t = lon + rng.normal(scale=3e-3, size=lon.size)
    h_t = rng.uniform(-1000.0, 100000.0, lat.size)
    enu = geo.geodetic_to_enu(lat_t, lon_t, h_t, lat, lon, h)
    ref = np.stack(pymap3d.geodetic2enu(lat_t, lon_t, h_t, lat, lon, h, deg=False), axis=-1)
    np.testing.assert_allclose(enu, ref, atol=1e-6, rtol=0)
    lat2, lon2, h2 = geo.enu_to_geodetic(enu, lat, lon, h)
    assert np.abs(lat2 - lat_t).max() < 1e-12
    ok = np.abs(lat_t) < np.pi / 2 - 1e-6
    assert lon_diff(lon2, lon_t)[ok].max() < 1e-12
    assert np.abs(h2 - h_t).max() < 1e-6
    ref_ecef = np.stack(pymap3d.enu2ecef(*enu.T, lat, lon, h, deg=False), axis=-1)
    np.testing.assert_allclose(geo.enu_to_ecef(enu, lat, lon, h), ref_ecef, atol=1e-6, rtol=0)


def test_rotation_enu_ecef_vs_pymap3d_vectors():
    lat, lon, _ = globe_points(2000, 4)
    R = geo.rotation_enu_ecef(lat, lon)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-15)
    v = np.random.default_rng(5).normal(size=(lat.size, 3))
    ref = np.stack(pymap3d.ecef2enuv(*v.T, lat, lon, deg=False), axis=-1)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, v), ref, atol=1e-14)


def test_local_frame_round_trips_and_degrees_at_the_boundary():
    frame = geo.LocalFrame.from_deg(47.3769, 8.5417, 408.0)
    assert frame.lat0 == pytest.approx(np.radians(47.3769))
    d = json.loads(json.dumps(frame.to_dict()))
    assert set(d) == {"lat0_deg", "lon0_deg", "h0"} and d["lat0_deg"] == pytest.approx(47.3769)
    assert geo.LocalFrame.from_dict(d) == frame
    lat_deg, lon_deg, h = 47.38, 8.55, 900.0
    enu = frame.to_enu_deg(lat_deg, lon_deg, h)
    ref = pymap3d.geodetic2enu(lat_deg, lon_deg, h, 47.3769, 8.5417, 408.0)
    np.testing.assert_allclose(enu, ref, atol=1e-6)
    np.testing.assert_allclose(frame.from_enu_deg(enu), (lat_deg, lon_deg, h), atol=1e-9)
    np.testing.assert_allclose(
        frame.enu_to_ecef(frame.ecef_to_enu(frame.origin_ecef + 10.0)), frame.origin_ecef + 10
    )
    np.testing.assert_allclose(frame.to_enu(frame.lat0, frame.lon0, frame.h0), 0.0, atol=1e-9)


def test_local_tangent_rotation():
    frame = geo.LocalFrame.from_deg(47.0, 8.0, 0.0)
    lat, lon = np.radians(47.01), np.radians(8.01)  # ~1.3 km away
    R = frame.R_enu_enulocal(lat, lon)
    # the local "up" seen from the origin frame equals the geodetic normal moved into ENU
    up_local_ecef = geo.rotation_enu_ecef(lat, lon)[2]
    np.testing.assert_allclose(R @ [0, 0, 1], frame.R_enu_ecef @ up_local_ecef, atol=1e-15)
    assert 1e-4 < np.arccos(R[2, 2]) < 3e-4  # radians between the two verticals


@SETTINGS
@given(
    st.floats(-np.pi / 2, np.pi / 2),
    st.floats(-np.pi, np.pi),
    st.floats(-1000.0, 100000.0),
    st.floats(-30000.0, 30000.0),
    st.floats(-30000.0, 30000.0),
    st.floats(-1000.0, 30000.0),
)
def test_property_geodetic_ecef_enu_round_trips(lat0, lon0, h0, e, n, u):
    frame = geo.LocalFrame(lat0, lon0, h0)
    enu = np.array([e, n, u])
    lat, lon, h = frame.from_enu(enu)
    np.testing.assert_allclose(frame.to_enu(lat, lon, h), enu, atol=1e-6)
    lat2, lon2, h2 = geo.ecef_to_geodetic(geo.geodetic_to_ecef(lat, lon, h))
    assert abs(lat2 - lat) < 1e-12 and abs(h2 - h) < 1e-6
    if abs(lat) < np.pi / 2 - 1e-6:
        assert lon_diff(lon2, lon) < 1e-12


def test_degrees_passed_as_radians_is_caught():
    with pytest.raises(ValueError, match=r"lat must be radians in \[-pi/2, pi/2\].*np.radians"):
        geo.geodetic_to_ecef(47.0, 8.0, 0.0)
    with pytest.raises(ValueError, match="LocalFrame.from_deg"):
        geo.LocalFrame(47.0, 8.0, 0.0)
    with pytest.raises(ValueError, match="exactly keys"):
        geo.LocalFrame.from_dict({"lat0": 0.8, "lon0_deg": 8.0, "h0": 0.0})
    with pytest.raises(ValueError, match="h0 must be a finite number"):
        geo.LocalFrame(0.1, 0.1, float("nan"))
    with pytest.raises(ValueError, match=r"^xyz must have shape \(\.\.\., 3\)"):
        geo.ecef_to_geodetic(np.zeros((4, 2)))
