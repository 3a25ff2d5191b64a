"""Calibration on rendered checkerboards of known geometry: intrinsics recovered, an outlier view dropped,
stereo extrinsics with fixed intrinsics, undistortion against OpenCV, zoom-curve model selection."""

import cv2
import numpy as np
import pytest

from uavloc.errors import InputError
from uavloc.geometry import PinholeCamera
from uavloc.stereo import (
    Checkerboard,
    calibrate_intrinsics,
    calibrate_stereo,
    find_corners,
    render_checkerboard,
)
from uavloc.stereo.checkerboard import board_pose
from uavloc.stereo.rig import undistort_pixels
from uavloc.stereo.zoom import fit_zoom_curve

CAM = PinholeCamera(320, 240, 300.0, 302.0, 161.0, 121.0, (-0.25, 0.08, 0.001, -0.0005, 0.0))
BOARD = Checkerboard(7, 5, 0.03)


@pytest.fixture(scope="module")
def views():
    rng = np.random.default_rng(0)
    poses, pts = [], []
    for i in range(10):
        T = board_pose(
            BOARD,
            rng.uniform(0.3, 0.45),
            rng.uniform(-0.5, 0.5, 3) * [1, 1, 0.3],
            rng.uniform(-0.03, 0.03, 2),
        )
        poses.append(T)
        pts.append(find_corners(render_checkerboard(CAM, T, BOARD, supersample=2, seed=i), BOARD))
    return poses, pts


def _truth(T):
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(BOARD.object_points(), rvec, T[:3, 3], CAM.K, np.array(CAM.dist))
    return uv.reshape(-1, 2)


def test_rendered_corners_sit_where_opencv_projects_them(views):
    poses, pts = views
    assert all(p is not None for p in pts)
    for T, p in zip(poses, pts):
        truth = _truth(T)
        q = p if np.abs(p - truth).max() < np.abs(p[::-1] - truth).max() else p[::-1]  # either end first
        err = np.linalg.norm(q - truth, axis=1)
        assert err.max() < 0.6 and err.mean() < 0.25


def test_intrinsics_recovered_and_outlier_view_dropped(views):
    _, pts = views
    res = calibrate_intrinsics(pts, BOARD, (320, 240))
    assert res.mean_error < 0.3 and len(res.dropped) == 0
    np.testing.assert_allclose([res.camera.fx, res.camera.fy], [CAM.fx, CAM.fy], rtol=0.01)
    np.testing.assert_allclose([res.camera.cx, res.camera.cy], [CAM.cx, CAM.cy], atol=1.5)
    # corrupt one view (a mis-ordered detection): it is the one dropped, the fit is unharmed
    bad = list(pts)
    rng = np.random.default_rng(1)
    bad[4] = pts[4] + rng.normal(0, 4.0, pts[4].shape)
    res2 = calibrate_intrinsics(bad, BOARD, (320, 240), target_mean_error=0.5)
    assert 4 in res2.dropped.tolist() and res2.mean_error <= 0.5
    np.testing.assert_allclose(res2.camera.fx, CAM.fx, rtol=0.01)


def test_stereo_extrinsics_with_fixed_intrinsics(views):
    poses, pts1 = views
    pts1 = list(pts1)
    # camera 2: 8 cm to the right, turned 5 degrees towards the board
    R21, _ = cv2.Rodrigues(np.array([0.0, np.deg2rad(5), 0.0]))
    T21 = np.eye(4)
    T21[:3, :3], T21[:3, 3] = R21, [-0.08, 0.0, 0.01]
    pts2 = [find_corners(render_checkerboard(CAM, T21 @ T, BOARD, supersample=2, seed=50 + i), BOARD)
            for i, T in enumerate(poses)]  # fmt: skip
    # keep the corner order consistent between cameras (OpenCV may flip a view)
    for i, T in enumerate(poses):
        for pts, TT in ((pts1, T), (pts2, T21 @ T)):
            if (
                pts[i] is not None
                and np.abs(pts[i][::-1] - _truth(TT)).max() < np.abs(pts[i] - _truth(TT)).max()
            ):
                pts[i] = pts[i][::-1].copy()
    res = calibrate_stereo(pts1, pts2, CAM, CAM, BOARD)
    assert res.mean_error < 0.3 and len(res.kept) >= 6
    np.testing.assert_allclose(res.T_21[:3, 3], T21[:3, 3], atol=0.003)
    ang = np.linalg.norm(cv2.Rodrigues(res.T_21[:3, :3] @ R21.T)[0])
    assert ang < np.deg2rad(0.2)


def test_undistort_matches_opencv_and_inverts_projection():
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.uniform(-0.4, 0.4, (50, 2)), rng.uniform(1, 2, 50)])
    uv_d, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), CAM.K, np.array(CAM.dist))
    uv_u = undistort_pixels(uv_d.reshape(-1, 2), CAM)
    ideal = X[:, :2] / X[:, 2:] * [CAM.fx, CAM.fy] + [CAM.cx, CAM.cy]
    np.testing.assert_allclose(uv_u, ideal, atol=1e-3)


def test_too_few_views_is_an_input_error():
    with pytest.raises(InputError, match="at least 3 views"):
        calibrate_intrinsics([None, None, np.zeros((35, 2))], BOARD, (320, 240))


def test_zoom_fit_selects_exponential_for_exponential_data_and_inverts():
    z = np.array([0, 10, 20, 30, 40, 55, 70, 80, 90, 95, 100.0])
    f = 1100 * np.exp(0.025 * z) + 300 + np.random.default_rng(0).normal(0, 3, z.size)
    fit = fit_zoom_curve(z, f)
    assert fit.kind == "exp" and fit.loo_rms < min(
        v["loo_rms"] for k, v in fit.candidates.items() if k != "exp"
    )
    np.testing.assert_allclose(fit.inverse(fit(np.array([33.0, 77.0]))), [33.0, 77.0], atol=0.05)
    lin = fit_zoom_curve(z, 540 + 0.3 * z + np.random.default_rng(1).normal(0, 0.2, z.size))
    assert lin.kind in ("poly1", "poly2")
    assert lin.params[-2] == pytest.approx(0.3, abs=0.02)
