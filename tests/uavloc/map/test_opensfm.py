"""OpenSfM / ODM shots: the pose convention (axis-angle R_cw, t = -R c, topocentric reference frame),
the camera convention (normalised focal, cx = W/2 - 0.5, k1 k2), the real 18-shot file, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, so3_exp, so3_log, transform_points
from uavloc.map import opensfm_camera, read_opensfm_shots


def opensfm_project(cam: dict, p_c: np.ndarray) -> np.ndarray:
    """OpenSfM's perspective projection, written from its documentation, to pixel coordinates."""
    x, y = p_c[:, 0] / p_c[:, 2], p_c[:, 1] / p_c[:, 2]
    r2 = x * x + y * y
    d = 1 + cam["k1"] * r2 + cam["k2"] * r2 * r2
    xn, yn = cam["focal"] * d * x, cam["focal"] * d * y  # normalised image coordinates
    size = max(cam["width"], cam["height"])
    return np.stack([xn * size - 0.5 + cam["width"] / 2.0, yn * size - 0.5 + cam["height"] / 2.0], -1)


def test_perspective_camera_projects_like_opensfm():
    cam = {
        "projection_type": "perspective",
        "width": 4000,
        "height": 2250,
        "focal": 0.5617,
        "k1": 0.006,
        "k2": 0.016,
    }
    pc = opensfm_camera(cam)
    assert (pc.cx, pc.cy, pc.fx, pc.fy) == (1999.5, 1124.5, 0.5617 * 4000, 0.5617 * 4000)
    rng = np.random.default_rng(0)
    p = np.stack([rng.uniform(-0.8, 0.8, 100), rng.uniform(-0.5, 0.5, 100), np.ones(100)], -1) * rng.uniform(
        5, 50, (100, 1)
    )
    uv, _ = pc.project(p)
    assert np.allclose(uv, opensfm_project(cam, p), atol=1e-9)


def write_shots(path, shots):
    feats = [
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [lon, lat, alt]},
            "properties": {
                "filename": name,
                "rotation": list(rot),
                "focal": 0.55,
                "width": 400,
                "height": 300,
            },
        }
        for name, lon, lat, alt, rot in shots
    ]
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))


def test_pose_convention_round_trip(tmp_path):
    """A camera posed in OpenSfM's topocentric frame at the reference: world points map to the same camera
    points through our T_cw, whatever LocalFrame the map uses."""
    ref = (46.84, -91.99, 190.0)  # reference_lla (lat, lon, alt)
    topo = LocalFrame.from_deg(*ref)
    rng = np.random.default_rng(1)
    R_sfm = so3_exp(rng.normal(size=3))
    c_topo = np.array([30.0, -20.0, 40.0])
    lat, lon, alt = topo.from_enu_deg(c_topo)
    write_shots(tmp_path / "shots.geojson", [("a.jpg", float(lon), float(lat), float(alt), so3_log(R_sfm))])
    points_topo = rng.uniform(-50, 50, (20, 3))
    expect_c = points_topo @ R_sfm.T - R_sfm @ c_topo  # OpenSfM: x_c = R x + t, t = -R c
    for frame in (
        topo,
        LocalFrame.from_deg(46.85, -92.0, 0.0),
    ):  # the reference itself, and a frame 1 km away
        (shot,) = read_opensfm_shots(tmp_path / "shots.geojson", frame, reference_lla_deg=ref)
        lat_p, lon_p, h_p = topo.from_enu(points_topo)
        p_frame = frame.to_enu(lat_p, lon_p, h_p)
        assert np.allclose(transform_points(shot.T_cw, p_frame), expect_c, atol=1e-6)
    assert shot.camera.fx == 0.55 * 400 and shot.camera.cx == 199.5


def test_real_shots_file(shared_data):
    d = shared_data / "nodeodm_brighton"
    frame = LocalFrame.from_deg(46.8426, -91.9940, 0.0)
    shots = read_opensfm_shots(d / "shots.geojson", frame, d / "cameras.json")
    assert len(shots) == 18 and len({s.name for s in shots}) == 18
    for s in shots:
        R = s.T_cw[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert R[2, 2] < -0.99  # optical axis (third row of R_cw) points down: a nadir survey
        assert s.camera.width == 4000 and s.camera.dist[:2] == (0.006, 0.016)
        assert abs(s.camera.fx - 0.558295426634887 * 4000) < 1e-6  # the shot's refined focal
        c = -R.T @ s.T_cw[:3, 3]
        assert np.allclose(c, frame.to_enu_deg(s.lat_deg, s.lon_deg, s.alt), atol=1e-9)
    # the survey's image x axes all point to azimuth 128-142 deg (the camera yaw of the flight)
    az = np.degrees([np.arctan2(s.T_cw[0, 0], s.T_cw[0, 1]) for s in shots]) % 360
    assert np.all((az > 125) & (az < 145))


@pytest.mark.parametrize(
    "props, match",
    [
        ({"focal": float("nan")}, "'focal' must be a finite number"),
        ({"rotation": [0.1, float("nan"), 0.0]}, "must be finite"),
        ({"rotation": [0.1, 0.2]}, "rotation"),
        ({"width": 0}, "width and height"),
    ],
)
def test_bad_shots_are_one_line_data_errors(tmp_path, props, match):
    feat = {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [-92.0, 46.8, 200.0]},
        "properties": {
            "filename": "x.jpg",
            "rotation": [3.0, 0.0, 0.0],
            "focal": 0.5,
            "width": 400,
            "height": 300,
        },
    }
    feat["properties"].update(props)
    path = tmp_path / "shots.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feat]}))
    with pytest.raises(DataError, match=match) as exc:
        read_opensfm_shots(path, LocalFrame.from_deg(46.8, -92.0))
    assert "\n" not in str(exc.value) and "x.jpg" in str(exc.value)


def test_missing_or_empty_shots_file(tmp_path):
    with pytest.raises(DataError, match="not found"):
        read_opensfm_shots(tmp_path / "none.geojson", LocalFrame.from_deg(46.8, -92.0))
    (tmp_path / "e.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    with pytest.raises(DataError, match="FeatureCollection"):
        read_opensfm_shots(tmp_path / "e.geojson", LocalFrame.from_deg(46.8, -92.0))
