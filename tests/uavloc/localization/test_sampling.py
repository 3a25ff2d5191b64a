"""Runtime hypotheses and anchors against the torch training code and OpenCV's projection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from models.pose_sampling import rotation_aware_hypotheses as torch_hypotheses
from uavloc.geometry.se3 import se3_exp
from uavloc.localization.sampling import (
    recenter_pose,
    rotation_aware_hypotheses,
    sample_anchors,
    uncenter_pose,
)


def test_hypotheses_equal_the_training_code():
    T = se3_exp(np.array([0.3, -0.2, 1.1, 20.0, -5.0, 300.0]))
    args = dict(
        yaw_offsets_deg=(0, -4, 4), pitch_offsets_deg=(0, 3), translation_offsets_m=((0, 0, 0), (5, -2, 1))
    )
    ours = rotation_aware_hypotheses(T, **args)
    ref = torch_hypotheses(torch.from_numpy(T)[None], **args)[0].numpy()
    assert ours.shape == (12, 4, 4)
    np.testing.assert_allclose(ours, ref, atol=1e-12)
    np.testing.assert_allclose(ours[0], T, atol=1e-12)  # the prior itself comes first


def test_anchors_reproject_to_their_pixels_with_their_depth():
    rng = np.random.default_rng(0)
    depth = rng.uniform(50, 80, (48, 64)).astype(np.float32)
    depth[:10] = 0  # sky: never sampled
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    T = se3_exp(np.array([0.1, 0.2, -0.3, 4.0, 1.0, 2.0]))
    points, pixels = sample_anchors(depth, K, T, 200, rng)
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, _ = cv2.projectPoints(points, rvec, T[:3, 3], K, None)
    np.testing.assert_allclose(uv[:, 0], pixels, atol=1e-6)
    assert np.all(pixels[:, 1] >= 10)
    z = (points @ T[:3, :3].T + T[:3, 3])[:, 2]
    np.testing.assert_allclose(z, depth[pixels[:, 1].astype(int), pixels[:, 0].astype(int)], rtol=1e-6)
    empty, _ = sample_anchors(np.zeros_like(depth), K, T, 10, rng)
    assert empty.shape == (0, 3)


def test_recentring_keeps_projections_and_inverts():
    T = se3_exp(np.array([0.1, -0.4, 0.2, 3e5, -2e5, 5e3]))
    origin = np.array([2.9e5, -1.7e5, 100.0])
    X = origin + np.array([[10.0, -3.0, 2.0]])
    Tc = recenter_pose(T, origin)
    np.testing.assert_allclose(
        Tc[:3, :3] @ (X - origin)[0] + Tc[:3, 3], T[:3, :3] @ X[0] + T[:3, 3], atol=1e-6
    )
    np.testing.assert_allclose(uncenter_pose(Tc, origin), T, atol=1e-9)


def test_prior_gate_matches_an_independent_distance_and_angle():
    from scipy.spatial.transform import Rotation

    from uavloc.localization.sampling import prior_gate

    rng = np.random.default_rng(4)
    T_prior = np.eye(4)
    T_prior[:3, :3] = Rotation.random(random_state=1).as_matrix()
    T_prior[:3, 3] = rng.normal(0, 100, 3)
    T = np.repeat(T_prior[None], 400, 0)
    T[:, :3, :3] = (
        Rotation.from_rotvec(np.radians(rng.uniform(0, 16, (400, 1))) * _unit(rng, 400)).as_matrix()
        @ T_prior[:3, :3]
    )
    c = np.linalg.inv(T_prior)[:3, 3] + rng.normal(0, 15, (400, 3))  # camera centres around the prior's
    T[:, :3, 3] = -np.einsum("mij,mj->mi", T[:, :3, :3], c)
    centres = np.linalg.inv(T)[:, :3, 3]
    dist = np.linalg.norm(centres - np.linalg.inv(T_prior)[:3, 3], axis=1)
    angle = np.degrees(
        (Rotation.from_matrix(T[:, :3, :3]) * Rotation.from_matrix(T_prior[:3, :3]).inv()).magnitude()
    )
    expected = (dist <= 20.0) & (angle <= 8.0)
    assert 20 < expected.sum() < 380
    np.testing.assert_array_equal(prior_gate(T_prior, 20.0, 8.0)(T), expected)
    # the same answer in a re-centred world frame (the solver's)
    origin = rng.normal(0, 1e3, 3)
    np.testing.assert_array_equal(
        prior_gate(recenter_pose(T_prior, origin), 20.0, 8.0)(recenter_pose(T, origin)), expected
    )


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_mean_reprojection_distance_matches_opencv():
    from uavloc.localization.sampling import mean_reprojection_distance

    rng = np.random.default_rng(5)
    points = rng.uniform([-50, -50, 80], [50, 50, 200], (300, 3))
    k = np.array([200.0, 210.0, 128.0, 96.0])
    K = np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1]])
    T_ref = np.eye(4)
    T = np.stack([se3_exp(rng.normal(0, [0.01] * 3 + [1.0] * 3)) for _ in range(5)])
    got = mean_reprojection_distance(T_ref, T, points, k)
    ref_uv = cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, None)[0][:, 0]
    for i in range(5):
        uv = cv2.projectPoints(points, cv2.Rodrigues(T[i, :3, :3])[0], T[i, :3, 3], K, None)[0][:, 0]
        assert got[i] == pytest.approx(np.linalg.norm(uv - ref_uv, axis=1).mean(), rel=1e-9)
    assert mean_reprojection_distance(T_ref, T_ref[None], points, k)[0] == 0.0
