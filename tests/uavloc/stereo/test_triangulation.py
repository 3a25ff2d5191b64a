"""Midpoint (paper formula and n-view least squares) vs DLT (cv2.triangulatePoints) vs ground truth."""

import numpy as np
import pytest

from uavloc.geometry import PinholeCamera
from uavloc.ptz.arena import look_at
from uavloc.stereo import (
    associate_and_triangulate,
    error_3d,
    midpoint_n,
    midpoint_two,
    pixel_rays,
    reprojection_errors,
    triangulate_dlt,
    triangulate_dlt_n,
)
from uavloc.stereo.triangulation import Rays

INTR = PinholeCamera(1280, 720, 900, 900, 639.5, 359.5, (-0.05, 0.01, 0.0, 0.0, 0.0))
CAMS = [
    look_at([-0.3, -0.6, 2.4], [4, 2, 1.2], INTR, "a"),
    look_at([8.3, -0.6, 2.4], [4, 2, 1.2], INTR, "b"),
    look_at([4.0, 5.0, 2.8], [4, 2, 1.2], INTR, "c"),
]


def _points(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform([1, 0.5, 0.5], [7, 3.5, 2.2], (n, 3))


def test_exact_pixels_recover_points_by_every_method():
    X = _points()
    uv = [c.project(X)[0] for c in CAMS]
    mid, gap = midpoint_two(pixel_rays(CAMS[0], uv[0]), pixel_rays(CAMS[1], uv[1]))
    np.testing.assert_allclose(mid, X, atol=1e-6)
    assert gap.max() < 1e-6
    np.testing.assert_allclose(triangulate_dlt(CAMS[0], CAMS[1], uv[0], uv[1]), X, atol=1e-6)
    np.testing.assert_allclose(triangulate_dlt_n(CAMS, uv), X, atol=1e-6)
    Xn, _ = midpoint_n([pixel_rays(c, u) for c, u in zip(CAMS, uv)])
    np.testing.assert_allclose(Xn, X, atol=1e-6)
    assert reprojection_errors(CAMS, uv, Xn).max() < 1e-4


def test_paper_two_ray_formula_equals_least_squares_midpoint_and_brute_force():
    rng = np.random.default_rng(1)
    r1 = Rays(rng.normal(size=(50, 3)), _unit(rng.normal(size=(50, 3))))
    r2 = Rays(rng.normal(size=(50, 3)), _unit(rng.normal(size=(50, 3))))
    mid, gap = midpoint_two(r1, r2)
    ls, _ = midpoint_n([r1, r2])
    np.testing.assert_allclose(mid, ls, atol=1e-9)
    # brute force: closest points by solving the 2x2 normal equations per pair
    for i in range(5):
        A = np.column_stack([r1.direction[i], -r2.direction[i]])
        s, t = np.linalg.lstsq(A, r2.origin[i] - r1.origin[i], rcond=None)[0]
        p, q = r1.origin[i] + s * r1.direction[i], r2.origin[i] + t * r2.direction[i]
        np.testing.assert_allclose(mid[i], (p + q) / 2, atol=1e-9)
        assert gap[i] == pytest.approx(np.linalg.norm(p - q))


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_noisy_pixels_midpoint_and_dlt_agree_within_millimetres():
    X = _points(500, 2)
    rng = np.random.default_rng(3)
    uv = [c.project(X)[0] + rng.normal(0, 0.5, (len(X), 2)) for c in CAMS[:2]]
    mid, _ = midpoint_two(pixel_rays(CAMS[0], uv[0]), pixel_rays(CAMS[1], uv[1]))
    dlt = triangulate_dlt(CAMS[0], CAMS[1], uv[0], uv[1])
    e_mid, e_dlt = error_3d(mid, X), error_3d(dlt, X)
    assert np.median(e_mid["norm"]) < 0.01 and np.median(e_dlt["norm"]) < 0.01
    assert np.median(np.linalg.norm(mid - dlt, axis=1)) < 0.003
    assert np.median(reprojection_errors(CAMS[:2], uv, mid)) < 1.0


def test_distance_gate_pairs_multiple_targets_and_rejects_ghosts():
    X = np.array([[2.0, 1.0, 1.0], [5.0, 3.0, 1.5], [6.0, 1.0, 0.8]])
    uv0 = CAMS[0].project(X)[0]
    uv1 = CAMS[1].project(X)[0][[2, 0, 1]]  # another order in camera 2
    uv1 = np.vstack([uv1, [[100.0, 100.0]]])  # a false positive only camera 2 sees
    P, idx, gap = associate_and_triangulate(CAMS[:2], [uv0, uv1], gate_m=0.05)
    order = np.argsort(idx[:, 0])
    np.testing.assert_allclose(P[order], X, atol=1e-6)
    np.testing.assert_array_equal(idx[order, 1], [1, 2, 0])
    # three cameras: the third joins each target and the result stays exact
    uv2 = CAMS[2].project(X)[0]
    P3, idx3, _ = associate_and_triangulate(CAMS, [uv0, uv1, uv2], gate_m=0.05)
    assert np.all(idx3[:, 2] >= 0)
    np.testing.assert_allclose(P3[np.argsort(idx3[:, 0])], X, atol=1e-6)
    # nothing passes a gate the rays miss by more than
    P0, _, _ = associate_and_triangulate(CAMS[:2], [uv0[:1], uv1[3:]], gate_m=0.05)
    assert len(P0) == 0


def test_rig_json_round_trip_and_errors(tmp_path):
    from uavloc.errors import DataError
    from uavloc.stereo.rig import load_rig, save_rig

    save_rig(tmp_path / "rig.json", CAMS[:2], {"ptz": {"position": [4, 5, 1.5], "yaw_deg": -90}})
    cams, d = load_rig(tmp_path / "rig.json")
    assert [c.name for c in cams] == ["a", "b"] and d["ptz"]["yaw_deg"] == -90
    np.testing.assert_allclose(cams[1].T_cw, CAMS[1].T_cw)
    assert cams[0].camera == CAMS[0].camera
    with pytest.raises(DataError, match="no such rig file"):
        load_rig(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(DataError, match="not a uavloc rig"):
        load_rig(tmp_path / "bad.json")
