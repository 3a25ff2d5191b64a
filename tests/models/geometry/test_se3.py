"""models.geometry.se3: equal to the numpy runtime in float64, autograd-checked Jacobians."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import uavloc.geometry as ng
from models.geometry import se3

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
SETTINGS = settings(max_examples=50, deadline=None)


def twists(n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = np.concatenate([[0.0, 1e-10], np.geomspace(1e-8, 1.0, 100), rng.uniform(0, 3.1, n)])
    w = rng.normal(size=(angles.size, 3))
    w *= (angles / np.linalg.norm(w, axis=1))[:, None]
    return np.concatenate([w, rng.normal(scale=20.0, size=w.shape)], axis=1)


@pytest.mark.parametrize("device", DEVICES)
def test_float64_equals_numpy(device):
    xi = twists()
    t = torch.tensor(xi, device=device)
    T = se3.se3_exp(t)
    T_np = ng.se3_exp(xi)
    np.testing.assert_allclose(T.cpu().numpy(), T_np, atol=1e-12)
    np.testing.assert_allclose(se3.se3_log(T).cpu().numpy(), ng.se3_log(T_np), atol=1e-11)
    np.testing.assert_allclose(se3.invert(T).cpu().numpy(), ng.invert(T_np), atol=1e-12)
    np.testing.assert_allclose(
        se3.compose(T, T.flip(0)).cpu().numpy(), ng.compose(T_np, T_np[::-1]), atol=1e-10
    )
    np.testing.assert_allclose(se3.adjoint(T).cpu().numpy(), ng.adjoint(T_np), atol=1e-12)
    X = np.random.default_rng(1).normal(scale=50, size=(xi.shape[0], 9, 3))
    np.testing.assert_allclose(
        se3.transform_points(T, torch.tensor(X, device=device)).cpu().numpy(),
        ng.transform_points(T_np, X),
        atol=1e-10,
    )
    np.testing.assert_allclose(
        se3.transform_points(T[0], torch.tensor(X[0, 0], device=device)).cpu().numpy(),
        ng.transform_points(T_np[0], X[0, 0]),
        atol=1e-10,
    )
    np.testing.assert_allclose(
        se3.pose_jacobian_left(torch.tensor(X, device=device)).cpu().numpy(), ng.pose_jacobian_left(X), atol=0
    )


def test_float32():
    xi = twists(seed=2)
    T32 = se3.se3_exp(torch.tensor(xi, dtype=torch.float32))
    assert T32.dtype == torch.float32
    np.testing.assert_allclose(T32.double().numpy(), ng.se3_exp(xi), atol=2e-5)
    back = se3.se3_log(T32).double().numpy()
    np.testing.assert_allclose(back[:, :3], xi[:, :3], atol=1e-5)


def test_pose_jacobian_left_vs_autograd():
    rng = np.random.default_rng(3)
    T = se3.se3_exp(torch.tensor(twists(5, 4)[-5:]))
    X = torch.tensor(rng.normal(scale=30, size=(5, 7, 3)))
    p = se3.transform_points(T, X)
    zero = torch.zeros(6, dtype=torch.float64)
    for i in range(5):  # one pose at a time: d(exp(delta) T_i X_i) / d delta, 7x3x6

        def moved(delta, i=i):
            return se3.transform_points(se3.compose(se3.se3_exp(delta), T[i]), X[i])

        J_auto = torch.autograd.functional.jacobian(moved, zero)
        torch.testing.assert_close(J_auto, se3.pose_jacobian_left(p[i]), atol=1e-10, rtol=0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_gradients_finite_at_identity(dtype):
    xi = torch.zeros(3, 6, dtype=dtype, requires_grad=True)
    T = se3.se3_exp(xi)
    (g,) = torch.autograd.grad(se3.se3_log(T).sum() + T.sum(), xi)
    assert torch.isfinite(g).all()
    J = torch.autograd.functional.jacobian(lambda x: se3.se3_log(se3.se3_exp(x)), torch.zeros(6, dtype=dtype))
    torch.testing.assert_close(J, torch.eye(6, dtype=dtype))


def test_gradcheck():
    for w in [np.zeros(3), np.full(3, 1e-4), np.array([0.4, -0.2, 0.9]), np.array([0.0, 2.9, 0.2])]:
        x = torch.tensor(np.concatenate([w, [1.0, -2.0, 0.5]]), requires_grad=True)
        assert torch.autograd.gradcheck(se3.se3_exp, (x,))
        assert torch.autograd.gradcheck(lambda v: se3.se3_log(se3.se3_exp(v)), (x,))


@SETTINGS
@given(st.tuples(*[st.floats(-1.7, 1.7)] * 3, *[st.floats(-100.0, 100.0)] * 3))
def test_property_round_trip(xi):
    t = torch.tensor(xi, dtype=torch.float64)
    torch.testing.assert_close(se3.se3_log(se3.se3_exp(t)), t, atol=1e-10, rtol=0)
    T = se3.se3_exp(t)
    torch.testing.assert_close(
        se3.compose(T, se3.invert(T)), torch.eye(4, dtype=torch.float64), atol=1e-12, rtol=0
    )


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"^xi must have shape \(\.\.\., 6\)"):
        se3.se3_exp(torch.zeros(2, 3))
    with pytest.raises(ValueError, match=r"^X_b must have shape"):
        se3.transform_points(torch.eye(4), torch.zeros(5, 2))
