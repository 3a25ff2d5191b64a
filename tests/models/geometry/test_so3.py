"""models.geometry.so3: equal to the numpy runtime in float64, sane in float32, finite gradients at 0."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import uavloc.geometry as ng
from models.geometry import so3

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
SETTINGS = settings(max_examples=50, deadline=None)


def rotvecs(n: int = 600, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = np.concatenate(
        [[0.0, 1e-12, 1e-7, np.pi - 1e-6], np.geomspace(1e-9, 1, 200), rng.uniform(0, 3.1, n)]
    )
    axes = rng.normal(size=(angles.size, 3))
    return axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]


@pytest.mark.parametrize("device", DEVICES)
def test_float64_equals_numpy(device):
    w = rotvecs()
    t = torch.tensor(w, device=device)
    R = so3.so3_exp(t)
    np.testing.assert_allclose(R.cpu().numpy(), ng.so3_exp(w), atol=1e-12)
    np.testing.assert_allclose(so3.so3_log(R).cpu().numpy(), ng.so3_log(ng.so3_exp(w)), atol=1e-12)
    q = np.random.default_rng(1).normal(size=(300, 4))
    qt = torch.tensor(q, device=device)
    np.testing.assert_allclose(so3.quat_to_matrix(qt).cpu().numpy(), ng.quat_to_matrix(q), atol=1e-12)
    Rq = ng.quat_to_matrix(q)
    np.testing.assert_allclose(
        so3.matrix_to_quat(torch.tensor(Rq)).numpy(), ng.matrix_to_quat(Rq), atol=1e-12
    )
    np.testing.assert_allclose(so3.rotvec_to_quat(t).cpu().numpy(), ng.rotvec_to_quat(w), atol=1e-12)
    np.testing.assert_allclose(
        so3.quat_multiply(qt, qt.flip(0)).cpu().numpy(), ng.quat_multiply(q, q[::-1]), atol=1e-12
    )
    np.testing.assert_allclose(so3.skew(t).cpu().numpy(), ng.skew(w), atol=0)


def test_float32_is_accurate_to_single_precision():
    w = rotvecs(seed=2)
    R32 = so3.so3_exp(torch.tensor(w, dtype=torch.float32))
    assert R32.dtype == torch.float32
    np.testing.assert_allclose(R32.double().numpy(), Rotation.from_rotvec(w).as_matrix(), atol=1e-6)
    back = so3.so3_log(R32).double().numpy()
    far = np.linalg.norm(w, axis=1) < 3.0
    np.testing.assert_allclose(back[far], w[far], atol=2e-6)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_gradients_are_finite_at_zero_rotation(dtype):
    w = torch.zeros(4, 3, dtype=dtype, requires_grad=True)
    R = so3.so3_exp(w)
    (g,) = torch.autograd.grad(so3.so3_log(R).sum() + R.sum(), w)
    assert torch.isfinite(g).all()
    # d log(exp(w)) / dw = I at 0
    J = torch.autograd.functional.jacobian(lambda x: so3.so3_log(so3.so3_exp(x)), torch.zeros(3, dtype=dtype))
    torch.testing.assert_close(J, torch.eye(3, dtype=dtype))
    q = torch.tensor([[1.0, 0, 0, 0]], dtype=dtype, requires_grad=True)
    (gq,) = torch.autograd.grad(so3.quat_to_rotvec(q).sum(), q)
    assert torch.isfinite(gq).all()


def test_gradcheck_exp_and_log():
    for w in [
        torch.zeros(3),
        torch.full((3,), 1e-5),
        torch.tensor([0.3, -1.2, 0.8]),
        torch.tensor([0.0, 3.0, 0.1]),
    ]:
        x = w.double().requires_grad_(True)
        assert torch.autograd.gradcheck(so3.so3_exp, (x,))
        assert torch.autograd.gradcheck(lambda v: so3.so3_log(so3.so3_exp(v)), (x,))
        assert torch.autograd.gradcheck(so3.rotvec_to_quat, (x,))


def test_exp_derivative_is_the_left_jacobian_at_zero():
    """d exp(w) R0 / dw at w=0 applied to a point is -[R0 x]x: compare autograd with the closed form."""
    R0 = torch.tensor(Rotation.from_rotvec([0.2, -0.5, 1.0]).as_matrix())
    x = torch.tensor([1.0, 2.0, -3.0], dtype=torch.float64)
    J = torch.autograd.functional.jacobian(
        lambda w: so3.so3_exp(w) @ R0 @ x, torch.zeros(3, dtype=torch.float64)
    )
    torch.testing.assert_close(J, -so3.skew(R0 @ x), atol=1e-12, rtol=0)


@SETTINGS
@given(st.tuples(*[st.floats(-1.7, 1.7)] * 3))
def test_property_torch_round_trip(w):
    t = torch.tensor(w, dtype=torch.float64)
    torch.testing.assert_close(so3.so3_log(so3.so3_exp(t)), t, atol=1e-12, rtol=0)
    q = so3.matrix_to_quat(so3.so3_exp(t))
    torch.testing.assert_close(so3.quat_to_matrix(q), so3.so3_exp(t), atol=1e-13, rtol=0)


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"^rotvec must have shape \(\.\.\., 3\)"):
        so3.so3_exp(torch.zeros(4))
    with pytest.raises(ValueError, match="must be a torch.Tensor"):
        so3.so3_exp(np.zeros(3))
    with pytest.raises(ValueError, match="floating-point"):
        so3.so3_exp(torch.zeros(3, dtype=torch.long))
