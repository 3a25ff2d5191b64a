"""PinholeCamera against OpenCV (projectPoints, undistortPoints, resize) and central differences."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavloc.geometry import PinholeCamera, pose_jacobian_left

CAMERAS = {
    # wide-angle barrel lens, principal point off-centre
    "barrel": PinholeCamera(1280, 720, 900.0, 905.0, 640.3, 359.7, (-0.28, 0.09, 0.0012, -0.0008, -0.012)),
    # mild pincushion with tangential terms, 4 coefficients given (k3 = 0)
    "pincushion": PinholeCamera(1920, 1080, 1450.0, 1448.0, 958.2, 541.9, (0.08, -0.15, -0.0005, 0.0009)),
    # ideal
    "ideal": PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5),
}
CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 1000, 1e-14)
SETTINGS = settings(max_examples=60, deadline=None)


def dist_arr(cam: PinholeCamera) -> np.ndarray:
    return np.array(cam.dist)


def points_in_view(cam: PinholeCamera, n: int = 3000, seed: int = 0) -> np.ndarray:
    """Camera-frame points whose projections fill the image (1 m to 2 km deep)."""
    rng = np.random.default_rng(seed)
    xn_max = np.array([cam.width / cam.fx, cam.height / cam.fy]) * 0.5
    xn = rng.uniform(-1, 1, (n, 2)) * xn_max
    z = rng.uniform(1.0, 2000.0, n)
    return np.concatenate([xn * z[:, None], z[:, None]], axis=1)


def cv2_project(cam: PinholeCamera, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    uv, J = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, dist_arr(cam))
    return uv[:, 0], J


@pytest.mark.parametrize("name", CAMERAS)
def test_project_matches_cv2(name):
    cam = CAMERAS[name]
    X = points_in_view(cam)
    uv, valid = cam.project(X)
    assert valid.all()
    ref, _ = cv2_project(cam, X)
    np.testing.assert_allclose(uv, ref, atol=1e-6, rtol=0)
    assert np.abs(uv - ref).max() < 1e-9


@pytest.mark.parametrize("name", CAMERAS)
def test_undistort_matches_cv2_where_it_converges(name):
    cam = CAMERAS[name]
    rng = np.random.default_rng(1)
    uv = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (3000, 2))
    ref_px = cv2.undistortPoints(uv[:, None], cam.K, dist_arr(cam), None, cam.K, criteria=CRITERIA)[:, 0]
    ref_n = cv2.undistortPoints(uv[:, None], cam.K, dist_arr(cam), criteria=CRITERIA)[:, 0]
    # where OpenCV's fixed-point iteration converged, its answer reprojects onto the input pixel
    reproj, _ = cv2_project(cam, np.concatenate([ref_n, np.ones((len(uv), 1))], axis=1))
    converged = np.abs(reproj - uv).max(axis=1) < 1e-9
    assert converged.mean() > 0.95
    mine_px = cam.undistort_points(uv)
    np.testing.assert_allclose(mine_px[converged], ref_px[converged], atol=1e-6, rtol=0)
    np.testing.assert_allclose(cam.pixel_to_normalized(uv)[converged], ref_n[converged], atol=1e-9, rtol=0)
    # ours reprojects to rounding level everywhere in the image
    xn = cam.pixel_to_normalized(uv)
    assert np.abs(cam.normalized_to_pixel(xn) - uv).max() < 1e-9


def test_undistort_beats_cv2_default_five_iterations():
    cam = CAMERAS["barrel"]
    corner = np.array([[0.0, 0.0], [cam.width - 1.0, cam.height - 1.0]])
    default = cv2.undistortPoints(corner[:, None], cam.K, dist_arr(cam))[:, 0]
    default_err = np.abs(cam.normalized_to_pixel(default) - corner).max()
    ours_err = np.abs(cam.normalized_to_pixel(cam.pixel_to_normalized(corner)) - corner).max()
    assert default_err > 1e-3 > 1e-9 > ours_err


def test_undistort_is_nan_beyond_the_fold():
    cam = PinholeCamera(100, 100, 100.0, 100.0, 49.5, 49.5, (-0.5, 0.0, 0.0, 0.0, 0.0))
    # r_d = r (1 - r^2 / 2) peaks at r_d = 0.544: 0.3 has a solution, 0.6 has none
    xn = cam.undistort(np.array([[0.3, 0.0], [0.6, 0.0]]))
    assert np.isfinite(xn[0]).all() and np.isnan(xn[1]).all()
    np.testing.assert_allclose(cam.distort(xn[:1]), [[0.3, 0.0]], atol=1e-15)


@pytest.mark.parametrize("name", CAMERAS)
def test_project_jacobian_vs_central_differences_and_cv2(name):
    cam = CAMERAS[name]
    X = points_in_view(cam, 200, 2)
    J = cam.project_jacobian(X)
    assert J.shape == (200, 2, 3)
    num = np.zeros_like(J)
    for k in range(3):
        h = 1e-6 * X[:, 2:3] * np.eye(3)[k]
        num[..., k] = (cam.project(X + h)[0] - cam.project(X - h)[0]) / (2 * h[:, k : k + 1])
    np.testing.assert_allclose(J, num, rtol=1e-6, atol=1e-8 * np.abs(J).max())
    # OpenCV's d uv / d tvec at rvec = tvec = 0 is d uv / d X, and d uv / d rvec there is the
    # left-perturbation rotation block: together they are project_jacobian @ pose_jacobian_left
    _, Jcv = cv2_project(cam, X)
    Jcv = Jcv[:, :6].reshape(200, 2, 6)
    np.testing.assert_allclose(J @ pose_jacobian_left(X), Jcv, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", CAMERAS)
def test_unproject_inverts_project(name):
    cam = CAMERAS[name]
    X = points_in_view(cam, 500, 3)
    uv, _ = cam.project(X)
    np.testing.assert_allclose(cam.unproject(uv, X[:, 2]), X, rtol=1e-11, atol=1e-9)
    # one depth for all points broadcasts
    assert cam.unproject(uv, 10.0).shape == (500, 3)


@SETTINGS
@given(
    st.floats(-0.5, 1279.5, exclude_max=True),
    st.floats(-0.5, 719.5, exclude_max=True),
    st.floats(0.1, 5000.0),
)
def test_property_unproject_project_round_trip(u, v, depth):
    cam = CAMERAS["barrel"]
    X = cam.unproject(np.array([u, v]), depth)
    assert X[2] == pytest.approx(depth)
    uv, valid = cam.project(X)
    assert valid
    np.testing.assert_allclose(uv, [u, v], atol=1e-8)


def test_project_marks_points_behind_invalid_but_finite():
    cam = CAMERAS["barrel"]
    uv, valid = cam.project(np.array([[0.1, 0.2, 5.0], [0.1, 0.2, -5.0], [0.0, 0.0, 0.0]]))
    assert valid.tolist() == [True, False, False]
    assert np.isfinite(uv).all()


def test_scaled_respects_pixel_centres():
    cam = CAMERAS["barrel"]
    X = points_in_view(cam, 100, 4)
    uv, _ = cam.project(X)
    for s in [0.5, 0.25, 2.0]:
        small = cam.scaled(s)
        assert (small.width, small.height) == (round(1280 * s), round(720 * s))
        np.testing.assert_allclose(small.project(X)[0], (uv + 0.5) * s - 0.5, atol=1e-9)
    half = cam.resized(641, 359)
    sx, sy = 641 / 1280, 359 / 720
    np.testing.assert_allclose(half.project(X)[0], (uv + 0.5) * [sx, sy] - 0.5, atol=1e-9)


def test_scaled_agrees_with_cv2_resize():
    """A column ramp resized by OpenCV reads, at each new pixel, the old column our camera maps it to."""
    cam = CAMERAS["ideal"]
    ramp = np.tile(np.arange(cam.width, dtype=np.float64), (cam.height, 1))
    for s in [0.5, 2.0]:
        new = cam.scaled(s)
        resized = cv2.resize(ramp, (new.width, new.height), interpolation=cv2.INTER_LINEAR)
        # a point on the optical ray through old column u lands on new column (u + 0.5) s - 0.5
        u_new = np.arange(4, new.width - 4, dtype=np.float64)
        u_old = (u_new - new.cx) / new.fx * cam.fx + cam.cx
        np.testing.assert_allclose(resized[new.height // 2, 4 : new.width - 4], u_old, atol=1e-9)


def test_dict_round_trip_is_json_friendly():
    for cam in CAMERAS.values():
        d = json.loads(json.dumps(cam.to_dict()))
        assert PinholeCamera.from_dict(d) == cam
    cam = PinholeCamera.from_K(CAMERAS["barrel"].K, 1280, 720, CAMERAS["barrel"].dist)
    assert cam == CAMERAS["barrel"]
    assert CAMERAS["pincushion"].dist[4] == 0.0 and len(CAMERAS["pincushion"].dist) == 5


def test_in_image_uses_pixel_centre_convention():
    cam = PinholeCamera(4, 3, 10.0, 10.0, 1.5, 1.0)
    uv = np.array([[-0.5, 0.0], [-0.51, 0.0], [3.49, 2.49], [3.5, 0.0], [0.0, 2.5], [1.0, -0.5]])
    assert cam.in_image(uv).tolist() == [True, False, True, False, False, True]
    assert cam.in_image(np.array([[0.0, 0.0], [-0.2, 0.0]]), margin=0.5).tolist() == [True, False]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fx": float("nan")}, "fx must be a finite positive focal length"),
        ({"fy": -3.0}, "fy must be a finite positive focal length"),
        ({"fx": 0.0}, "fx must be a finite positive"),
        ({"cx": float("inf")}, "cx must be a finite number"),
        ({"width": 0}, "width must be a positive integer"),
        ({"height": 10.5}, "height must be a positive integer"),
        ({"dist": (0.1, 0.2)}, "dist must be 4 or 5 finite OpenCV coefficients"),
        ({"dist": (0.1, 0.0, 0.0, float("nan"), 0.0)}, "dist must be 4 or 5 finite"),
    ],
)
def test_bad_intrinsics_are_one_line_errors(kwargs, match):
    args = {"width": 640, "height": 480, "fx": 500.0, "fy": 500.0, "cx": 319.5, "cy": 239.5} | kwargs
    with pytest.raises(ValueError, match=match) as info:
        PinholeCamera(**args)
    assert "\n" not in str(info.value)


def test_bad_inputs_name_the_argument_and_fix():
    cam = CAMERAS["barrel"]
    with pytest.raises(ValueError, match=r"^points_c must have shape \(\.\.\., 3\), got \(5, 2\)"):
        cam.project(np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"^uv must have shape \(\.\.\., 2\)"):
        cam.unproject(np.zeros((5, 3)), 1.0)
    with pytest.raises(ValueError, match="depth shape"):
        cam.unproject(np.zeros((5, 2)), np.ones(4))
    with pytest.raises(ValueError, match=r"missing keys \['fy'\], unknown keys \['fY'\]"):
        PinholeCamera.from_dict({"width": 1, "height": 1, "fx": 1, "fY": 1, "cx": 0, "cy": 0})
    with pytest.raises(ValueError, match="no skew"):
        PinholeCamera.from_K([[500, 1, 320], [0, 500, 240], [0, 0, 1]], 640, 480)
