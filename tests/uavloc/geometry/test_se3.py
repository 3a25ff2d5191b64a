"""uavloc.geometry.se3 against the matrix exponential (scipy.linalg.expm) and central differences."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uavloc.geometry import se3
from uavloc.geometry.rotations import skew

SETTINGS = settings(max_examples=60, deadline=None)


def twist_hat(xi: np.ndarray) -> np.ndarray:
    """4x4 Lie-algebra matrix of xi = [w, v], built by hand for the expm reference."""
    M = np.zeros(xi.shape[:-1] + (4, 4))
    M[..., :3, :3] = skew(xi[..., :3])
    M[..., :3, 3] = xi[..., 3:]
    return M


def random_twists(n: int, max_angle: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, 3))
    w *= rng.uniform(0, max_angle, (n, 1)) / np.linalg.norm(w, axis=1, keepdims=True)
    return np.concatenate([w, rng.normal(scale=20.0, size=(n, 3))], axis=1)


def random_poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=seed).as_matrix()
    return se3.make_pose(R, rng.normal(scale=100.0, size=(n, 3)))


@pytest.mark.parametrize("max_angle", [1e-9, 1e-4, 0.3, 1.0, 3.1])
def test_exp_matches_expm_and_log_inverts(max_angle):
    xi = random_twists(200, max_angle)
    ref = np.stack([scipy.linalg.expm(m) for m in twist_hat(xi)])
    np.testing.assert_allclose(se3.se3_exp(xi), ref, atol=1e-12)
    np.testing.assert_allclose(se3.se3_log(se3.se3_exp(xi)), xi, atol=1e-12)


def test_exp_of_pure_translation_and_zero():
    np.testing.assert_array_equal(se3.se3_exp(np.zeros(6)), np.eye(4))
    np.testing.assert_allclose(se3.se3_exp([0, 0, 0, 1, 2, 3])[:3, 3], [1, 2, 3])


def test_log_near_pi():
    for angle in [np.pi, np.pi - 1e-10, np.pi - 1e-5]:
        T = se3.make_pose(Rotation.from_rotvec([0, angle, 0]).as_matrix(), [1.0, -2.0, 3.0])
        np.testing.assert_allclose(se3.se3_exp(se3.se3_log(T)), T, atol=1e-12)


def test_compose_invert_transform_points():
    A, B = random_poses(50, 1), random_poses(50, 2)
    X = np.random.default_rng(3).normal(size=(50, 7, 3))
    AB = se3.compose(A, B)
    np.testing.assert_allclose(
        se3.transform_points(AB, X), se3.transform_points(A, se3.transform_points(B, X)), atol=1e-9
    )
    np.testing.assert_allclose(se3.compose(A, se3.invert(A)), np.broadcast_to(np.eye(4), A.shape), atol=1e-12)
    np.testing.assert_allclose(se3.invert(A), np.linalg.inv(A), atol=1e-12)
    # by hand: x_a = R x_b + t
    R, t = se3.split_pose(A)
    np.testing.assert_allclose(se3.transform_points(A[0], X[0]), X[0] @ R[0].T + t[0], atol=1e-12)
    np.testing.assert_allclose(se3.transform_points(A[0], X[0, 0]), R[0] @ X[0, 0] + t[0], atol=1e-12)
    # one pose for many batches of points broadcasts
    assert se3.transform_points(A[0], X).shape == X.shape


def test_adjoint_moves_twists_between_frames():
    T = random_poses(20, 4)
    xi = random_twists(20, 1.0, 5)
    lhs = se3.compose(se3.compose(T, se3.se3_exp(xi)), se3.invert(T))
    rhs = se3.se3_exp(np.einsum("nij,nj->ni", se3.adjoint(T), xi))
    np.testing.assert_allclose(lhs, rhs, atol=1e-9)


def test_pose_jacobian_left_against_central_differences():
    T = random_poses(10, 6)
    X = np.random.default_rng(7).normal(scale=30.0, size=(10, 5, 3))
    p = se3.transform_points(T, X)
    J = se3.pose_jacobian_left(p)
    assert J.shape == (10, 5, 3, 6)
    h = 1e-6
    num = np.zeros_like(J)
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        plus = se3.transform_points(se3.compose(se3.se3_exp(d), T), X)
        minus = se3.transform_points(se3.compose(se3.se3_exp(-d), T), X)
        num[..., k] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(J, num, atol=1e-7)


finite = st.floats(-50.0, 50.0, allow_nan=False)
twist = st.tuples(*[st.floats(-1.8, 1.8, allow_nan=False)] * 3, finite, finite, finite).map(np.array)


@SETTINGS
@given(twist)
def test_property_exp_log_round_trip(xi):
    np.testing.assert_allclose(se3.se3_log(se3.se3_exp(xi)), xi, atol=1e-11)


@SETTINGS
@given(twist, twist)
def test_property_invert_compose(a, b):
    A, B = se3.se3_exp(a), se3.se3_exp(b)
    np.testing.assert_allclose(
        se3.invert(se3.compose(A, B)), se3.compose(se3.invert(B), se3.invert(A)), atol=1e-11
    )


def test_bad_shapes_name_the_argument():
    with pytest.raises(ValueError, match=r"^xi must have shape \(\.\.\., 6\)"):
        se3.se3_exp(np.zeros(3))
    with pytest.raises(ValueError, match=r"^X_b must have shape \(\.\.\., 3\)"):
        se3.transform_points(np.eye(4), np.zeros((5, 4)))
    with pytest.raises(ValueError, match=r"^T must have shape \(\.\.\., 4, 4\)"):
        se3.se3_log(np.eye(3))
