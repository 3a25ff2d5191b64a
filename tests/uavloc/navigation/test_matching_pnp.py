"""Matching (combined cost, one-to-one, geometric consistency), segment PnP and its covariance, maps I/O."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import PinholeCamera, invert, make_pose, se3_exp, so3_exp, so3_log
from uavloc.navigation.maps import FrameSegments, SegmentMap, build_global_map, local_map
from uavloc.navigation.matching import MatchConfig, SegmentMatcher
from uavloc.navigation.pnp import PnPConfig, body_pose_covariance, solve_segment_pnp

CAM = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)


def _world(n=12, seed=0):
    rng = np.random.default_rng(seed)
    cents = rng.uniform([-4, -4, 0], [4, 4, 2], (n, 3))
    desc = rng.standard_normal((n, 8)).astype(np.float32)
    labels = rng.integers(0, 7, n)
    return SegmentMap(np.arange(n), desc, cents, labels, np.zeros((n, 2))), rng


def _frame_of(gmap, idx, T_wc, rng, desc_noise=0.05):
    """A frame that sees map segments ``idx`` (a small point blob around each centroid)."""
    T_cw = invert(T_wc)
    segs = [gmap.centroids[i] @ T_cw[:3, :3].T + T_cw[:3, 3] + rng.normal(0, 0.01, (20, 3)) for i in idx]
    segs = [s - s.mean(0) + (gmap.centroids[i] @ T_cw[:3, :3].T + T_cw[:3, 3]) for s, i in zip(segs, idx)]
    desc = gmap.descriptors[idx] + desc_noise * rng.standard_normal((len(idx), gmap.descriptor_dim))
    return FrameSegments.from_list(0.0, segs, gmap.labels[idx], np.zeros((len(idx), 2)), descriptors=desc,
                                   instance_ids=np.asarray(idx))  # fmt: skip


def test_matching_recovers_correspondences_one_to_one_and_drops_inconsistent():
    gmap, rng = _world()
    T_wc = make_pose(so3_exp([0.1, 0.2, 0.3]), [0.2, -0.1, 1.0])
    idx = np.array([0, 2, 3, 5, 7, 9])
    frame = _frame_of(gmap, idx, T_wc, rng)
    T_pred = se3_exp([0.01, 0, 0.02, 0.15, -0.1, 0.05]) @ T_wc  # an EKF prediction 20 cm off
    m = SegmentMatcher(gmap, MatchConfig(k=5)).match(local_map(frame, T_pred))
    assert len(m) == len(idx) and np.array_equal(gmap.ids[m.map], idx[m.local])
    # a duplicated local segment (same descriptor and place) can only take one map segment
    dup = _frame_of(gmap, np.r_[idx, idx[:1]], T_wc, rng)
    m2 = SegmentMatcher(gmap).match(local_map(dup, T_pred))
    assert len(np.unique(m2.map)) == len(m2.map) == len(idx)
    # a wrong match (descriptor of another map segment, placed far away) is removed by the geometry check
    bad = _frame_of(gmap, idx, T_wc, rng)
    bad.descriptors[0] = gmap.descriptors[11]
    bad.points[bad.offsets[0] : bad.offsets[1]] += [
        2.0,
        1.5,
        0.0,
    ]  # 2.5 m off its map partner, within the gate
    gmap.centroids[11] = gmap.centroids[idx[0]]
    m3 = SegmentMatcher(gmap, MatchConfig(max_centroid_m=4.0, w_centroid=0.0, w_label=0.0)).match(
        local_map(bad, T_pred)
    )
    assert 11 not in gmap.ids[m3.map] and len(m3) == len(idx) - 1


def test_descriptor_distance_gate_refuses_unlike_segments():
    """A segment whose descriptor is like no map segment's matches the nearest one by place unless
    ``max_desc_dist`` is set; the kept matches are a subset with the same counts."""
    gmap, rng = _world()
    T_wc = make_pose(so3_exp([0.1, 0.2, 0.3]), [0.2, -0.1, 1.0])
    idx = np.array([0, 2, 3, 5])
    frame = _frame_of(gmap, idx, T_wc, rng)
    frame.descriptors[0] = 10.0  # far from every map descriptor (unit normal codes)
    loose = SegmentMatcher(gmap).match(local_map(frame, T_wc))
    gated = SegmentMatcher(gmap, MatchConfig(max_desc_dist=2.0)).match(local_map(frame, T_wc))
    assert 0 in loose.local and len(loose) == len(idx)
    assert 0 not in gated.local and np.array_equal(gmap.ids[gated.map], idx[gated.local])
    sub = loose.subset(loose.local != 0)
    assert np.array_equal(sub.map, gated.map) and sub.n_assigned == loose.n_assigned


def test_label_and_centroid_terms_decide_between_equal_descriptors():
    gmap, rng = _world(4)
    gmap.descriptors[:] = gmap.descriptors[0]  # descriptors alone cannot decide
    gmap.labels[:] = [0, 1, 2, 3]
    gmap.centroids[:] = [[0, 0, 0], [0.3, 0, 0], [3, 0, 0], [0, 3, 0]]
    T_wc = np.eye(4)
    f = FrameSegments.from_list(
        0.0, [np.zeros((5, 3)) + [0.32, 0, 0]], [0], [[0, 0]], descriptors=gmap.descriptors[:1]
    )
    by_centroid = SegmentMatcher(gmap, MatchConfig(w_label=0.0)).match(local_map(f, T_wc))
    by_label = SegmentMatcher(gmap, MatchConfig(w_label=5.0)).match(local_map(f, T_wc))
    assert gmap.ids[by_centroid.map].tolist() == [1] and gmap.ids[by_label.map].tolist() == [0]


def test_segment_pnp_recovers_pose_and_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    T_cw = make_pose(so3_exp([0.05, -0.1, 0.02]), [0.3, -0.2, 4.0])
    X = rng.uniform([-3, -2, -1], [3, 2, 1], (8, 3))
    Xc = X @ T_cw[:3, :3].T + T_cw[:3, 3]
    uv = Xc[:, :2] / Xc[:, 2:] * 525.0 + [319.5, 239.5]
    sol = solve_segment_pnp(X, uv, CAM.K)
    assert sol.T_cw is not None and sol.inliers.all() and sol.rms_px < 1e-4
    np.testing.assert_allclose(sol.T_cw, T_cw, atol=1e-5)
    # against OpenCV's own iterative solver on the same data
    ok, rvec, tvec = cv2.solvePnP(X, uv, CAM.K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    np.testing.assert_allclose(sol.T_cw[:3, 3], tvec[:, 0], atol=1e-5)
    # covariance: Monte Carlo of the LM solution under 2 px noise vs the predicted covariance
    cfg = PnPConfig(sigma_px=2.0, ransac_px=50.0)
    deltas = []
    for _ in range(150):
        s = solve_segment_pnp(X, uv + rng.normal(0, 2.0, uv.shape), CAM.K, cfg)
        d = s.T_cw @ invert(T_cw)
        deltas.append(np.r_[so3_log(d[:3, :3]), d[:3, 3]])
    emp = np.cov(np.asarray(deltas).T)
    pred = solve_segment_pnp(X, uv, CAM.K, cfg).cov_delta
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(pred)), rtol=0.35)
    assert solve_segment_pnp(X[:3], uv[:3], CAM.K).T_cw is None  # fewer than 4 matches


def test_body_pose_covariance_is_the_jacobian_of_the_frame_change():
    rng = np.random.default_rng(1)
    T_cw = make_pose(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    T_bc = make_pose(so3_exp(rng.normal(size=3)), rng.normal(size=3) * 0.1)
    p0, R0, _ = body_pose_covariance(np.eye(6), T_cw, T_bc)
    J = np.zeros((6, 6))
    for i in range(6):
        d = np.zeros(6)
        d[i] = 1e-6
        p, R, _ = body_pose_covariance(np.eye(6), se3_exp(d) @ T_cw, T_bc)
        J[:, i] = np.r_[p - p0, so3_log(R0.T @ R)] / 1e-6
    _, _, cov = body_pose_covariance(np.diag(np.arange(1.0, 7.0)), T_cw, T_bc)
    np.testing.assert_allclose(cov, J @ np.diag(np.arange(1.0, 7.0)) @ J.T, atol=1e-5)


def test_global_map_merges_observations_and_round_trips(tmp_path):
    gmap, rng = _world(5)
    poses = [make_pose(so3_exp([0, 0, a]), [0, 0, 1.0]) for a in (0.0, 0.3, 0.6)]
    frames = [_frame_of(gmap, np.array([0, 1, 2, 3, 4]), T, rng) for T in poses]
    for f, T in zip(frames, poses):
        f.T_wc = T
    built = build_global_map(frames)
    assert len(built) == 5 and np.all(built.n_observations == 3)
    np.testing.assert_allclose(built.centroids[np.argsort(built.ids)], gmap.centroids, atol=0.01)
    for f in frames:  # without instance ids the label + radius rule must give the same map
        f.instance_ids[:] = -1
    assert len(build_global_map(frames, merge_radius_m=0.3)) == 5
    built.save(tmp_path / "map.npz")
    back = SegmentMap.load(tmp_path / "map.npz")
    assert np.array_equal(back.ids, built.ids) and np.allclose(back.points, built.points)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(DataError, match="not a segment map"):
        SegmentMap.load(tmp_path / "bad.npz")
    with pytest.raises(DataError, match="build-map"):
        SegmentMap.load(tmp_path / "missing.npz")
