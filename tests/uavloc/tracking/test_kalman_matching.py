"""Kalman filters against a plain float64 per-track reference, and the assignment against brute force."""

import itertools

import numpy as np
import pytest

from uavloc.tracking.kalman import KalmanFilterXYAH, KalmanFilterXYWH, xyah_to_xyxy, xyxy_to_xyah
from uavloc.tracking.matching import fuse_score, iou_matrix, linear_assignment


def _reference_update(mean, cov, z, R):
    H = np.eye(4, 8)
    S = H @ cov @ H.T + R
    K = cov @ H.T @ np.linalg.inv(S)
    return mean + K @ (z - H @ mean), (np.eye(8) - K @ H) @ cov


@pytest.mark.parametrize("cls", [KalmanFilterXYAH, KalmanFilterXYWH])
def test_batched_filter_equals_textbook_kalman(cls):
    kf = cls(size_floor_px=0.0)
    rng = np.random.default_rng(0)
    z0 = np.column_stack(
        [rng.uniform(0, 100, 5), rng.uniform(0, 100, 5), rng.uniform(0.5, 2, 5), rng.uniform(3, 30, 5)]
    )
    mean, cov = kf.initiate(z0)
    mean_p, cov_p = kf.predict(mean, cov)
    for i in range(5):  # reference predict: F x, F P F^T + Q
        Q = np.diag(kf._process_std(mean[i : i + 1])[0] ** 2)
        np.testing.assert_allclose(mean_p[i], kf.F @ mean[i])
        np.testing.assert_allclose(cov_p[i], kf.F @ cov[i] @ kf.F.T + Q, rtol=1e-12)
    z = z0 + rng.normal(0, 1, z0.shape)
    mean_u, cov_u = kf.update(mean_p, cov_p, z)
    for i in range(5):
        R = np.diag(kf._measure_std(mean_p[i : i + 1])[0] ** 2)
        m_ref, c_ref = _reference_update(mean_p[i], cov_p[i], z[i], R)
        np.testing.assert_allclose(mean_u[i], m_ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(cov_u[i], c_ref, rtol=1e-8, atol=1e-10)


def test_size_floor_widens_noise_of_tiny_boxes():
    z = np.array([[10.0, 10.0, 1.0, 2.0]])
    tight = KalmanFilterXYAH(size_floor_px=0.0).initiate(z)[1][0, 0, 0]
    floored = KalmanFilterXYAH(size_floor_px=8.0).initiate(z)[1][0, 0, 0]
    assert floored == pytest.approx(tight * 16)


def test_box_conversions_round_trip():
    b = np.array([[1.0, 2.0, 5.0, 10.0]])
    np.testing.assert_allclose(xyah_to_xyxy(xyxy_to_xyah(b)), b)


def test_iou_and_score_fusion():
    a = np.array([[0, 0, 10, 10.0]])
    b = np.array([[5, 0, 15, 10.0], [20, 20, 30, 30.0]])
    np.testing.assert_allclose(iou_matrix(a, b), [[50 / 150, 0.0]])
    np.testing.assert_allclose(fuse_score(1 - iou_matrix(a, b), np.array([0.5, 1.0])), [[1 - 50 / 300, 1.0]])


def test_linear_assignment_is_optimal_and_respects_threshold():
    rng = np.random.default_rng(3)
    for _ in range(20):
        cost = rng.uniform(0, 1, (4, 5))
        thresh = 0.6
        m, ur, uc = linear_assignment(cost, thresh)
        assert np.all(cost[m[:, 0], m[:, 1]] <= thresh)
        # brute force: best total with the most pairs among assignments within the threshold
        best = (0, 0.0)
        for perm in itertools.permutations(range(5), 4):
            pairs = [(i, j) for i, j in enumerate(perm) if cost[i, j] <= thresh]
            key = (len(pairs), -sum(cost[i, j] for i, j in pairs))
            best = max(best, key)
        assert len(m) == best[0]
        assert -cost[m[:, 0], m[:, 1]].sum() == pytest.approx(best[1])
        assert len(ur) + len(m) == 4 and len(uc) + len(m) == 5
