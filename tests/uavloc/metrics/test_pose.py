"""Pose errors against scipy's rotation distance and hand-made cases; recall definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uavloc.metrics.pose import camera_centres, pose_errors, pose_recalls, summarize_pose_errors


def _pose(R_wc: np.ndarray, centre: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ centre
    return T


def test_errors_match_scipy_and_known_offsets():
    rng = np.random.default_rng(0)
    R_gt = Rotation.random(20, random_state=1)
    delta = Rotation.from_rotvec(rng.normal(size=(20, 3)) * 0.05)
    c_gt = rng.normal(size=(20, 3)) * 100
    shift = rng.normal(size=(20, 3))
    T_gt = np.stack([_pose(R.as_matrix(), c) for R, c in zip(R_gt, c_gt)])
    T_est = np.stack([_pose((d * R).as_matrix(), c + s) for R, d, c, s in zip(R_gt, delta, c_gt, shift)])
    err = pose_errors(T_est, T_gt)
    np.testing.assert_allclose(err["translation_m"], np.linalg.norm(shift, axis=1), atol=1e-9)
    np.testing.assert_allclose(err["rotation_deg"], np.degrees(delta.magnitude()), atol=1e-7)
    np.testing.assert_allclose(camera_centres(T_gt), c_gt, atol=1e-9)


def test_yaw_error_is_the_heading_difference():
    # Camera looking north, tilted 40 deg down; the estimate is turned 170 deg about world z.
    base = Rotation.from_euler(
        "xyz", [-90 - 40, 0, 0], degrees=True
    )  # camera z forward -> north, pitched down
    turned = Rotation.from_euler("z", 170, degrees=True) * base
    err = pose_errors(
        _pose(turned.as_matrix(), np.zeros(3))[None], _pose(base.as_matrix(), np.zeros(3))[None]
    )
    assert err["yaw_deg"][0] == pytest.approx(170.0, abs=1e-6)
    # A nadir camera turned 30 deg about the vertical: still a 30 deg yaw error.
    nadir = Rotation.from_euler("x", 180, degrees=True)
    err = pose_errors(
        _pose((Rotation.from_euler("z", 30, degrees=True) * nadir).as_matrix(), np.zeros(3))[None],
        _pose(nadir.as_matrix(), np.zeros(3))[None],
    )
    assert err["yaw_deg"][0] == pytest.approx(30.0, abs=1e-6)


def test_recalls_count_failures_as_misses():
    out = pose_recalls(np.array([0.5, 2.0, 4.0, np.nan]), np.array([0.5, 0.5, 6.0, 0.1]))
    assert out["recall_1m_1deg"] == 0.25 and out["recall_3m_3deg"] == 0.5 and out["recall_5m_5deg"] == 0.5
    assert out["recall_5m"] == 0.75 and out["recall_5deg"] == 0.75
    summary = summarize_pose_errors(
        {
            "translation_m": np.array([1.0, 3.0]),
            "rotation_deg": np.array([2.0, 4.0]),
            "yaw_deg": np.array([1.0, np.nan]),
        },
        success=np.array([True, False]),
    )
    assert (
        summary["median_translation_m"] == 2.0
        and summary["median_yaw_deg"] == 1.0
        and summary["success_rate"] == 0.5
    )
