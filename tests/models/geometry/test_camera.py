"""models.geometry.camera: equal to the numpy PinholeCamera (itself checked against OpenCV) and to autograd."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from models.geometry import camera as tc
from models.geometry import se3
from uavloc.geometry import PinholeCamera

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
CAM = PinholeCamera(1280, 720, 900.0, 905.0, 640.3, 359.7, (-0.28, 0.09, 0.0012, -0.0008, -0.012))


def points(n: int = 1000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xn = rng.uniform(-1, 1, (n, 2)) * [0.7, 0.4]
    z = rng.uniform(1.0, 1000.0, n)
    return np.concatenate([xn * z[:, None], z[:, None]], axis=1)


@pytest.mark.parametrize("device", DEVICES)
def test_float64_equals_numpy(device):
    X = points()
    intr, dist = tc.camera_tensors(CAM, torch.float64, device)
    Xt = torch.tensor(X, device=device)
    uv, valid = tc.project(Xt, intr, dist)
    uv_np, valid_np = CAM.project(X)
    np.testing.assert_allclose(uv.cpu().numpy(), uv_np, atol=1e-9)
    assert valid.cpu().numpy().tolist() == valid_np.tolist()
    np.testing.assert_allclose(
        tc.project_jacobian(Xt, intr, dist).cpu().numpy(), CAM.project_jacobian(X), atol=1e-9
    )
    np.testing.assert_allclose(tc.unproject(uv, Xt[:, 2], intr, dist).cpu().numpy(), X, rtol=1e-11, atol=1e-9)
    xd = CAM.distort(X[:, :2] / X[:, 2:])
    np.testing.assert_allclose(
        tc.undistort(torch.tensor(xd, device=device), dist).cpu().numpy(), CAM.undistort(xd), atol=1e-13
    )


def test_no_distortion_and_float32():
    X = points(200, 1)
    ideal = PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)
    intr = torch.tensor([500.0, 500.0, 319.5, 239.5])
    uv, _ = tc.project(torch.tensor(X, dtype=torch.float32), intr)
    assert uv.dtype == torch.float32
    np.testing.assert_allclose(uv.double().numpy(), ideal.project(X)[0], atol=1e-3)
    intr32, dist32 = tc.camera_tensors(CAM)
    uv32, _ = tc.project(torch.tensor(X, dtype=torch.float32), intr32, dist32)
    np.testing.assert_allclose(uv32.double().numpy(), CAM.project(X)[0], atol=2e-3)


def test_project_jacobian_vs_autograd():
    X = torch.tensor(points(50, 2))
    intr, dist = tc.camera_tensors(CAM, torch.float64)
    J = tc.project_jacobian(X, intr, dist)
    J_auto = torch.autograd.functional.jacobian(lambda p: tc.project(p, intr, dist)[0].sum(0), X)  # 2 x N x 3
    torch.testing.assert_close(J_auto.permute(1, 0, 2), J, atol=1e-10, rtol=1e-10)


def test_projection_pose_chain_vs_autograd():
    """d uv(exp(delta) T X) / d delta = project_jacobian @ pose_jacobian_left: the LM's Jacobian."""
    T = se3.se3_exp(torch.tensor([0.1, -0.2, 0.05, 0.3, -0.1, 2.0], dtype=torch.float64))
    X = torch.tensor(points(40, 3))
    X_w = se3.transform_points(se3.invert(T), X)
    intr, dist = tc.camera_tensors(CAM, torch.float64)

    def uv_of(delta):
        return tc.project(se3.transform_points(se3.compose(se3.se3_exp(delta), T), X_w), intr, dist)[0]

    J_auto = torch.autograd.functional.jacobian(uv_of, torch.zeros(6, dtype=torch.float64))  # N x 2 x 6
    p = se3.transform_points(T, X_w)
    J = tc.project_jacobian(p, intr, dist) @ se3.pose_jacobian_left(p)
    torch.testing.assert_close(J_auto, J, atol=1e-9, rtol=1e-9)


def test_batched_intrinsics_and_gradients():
    X = torch.tensor(points(30, 4)).reshape(3, 10, 3)
    intr = torch.tensor(
        [[900.0, 905.0, 640.0, 360.0], [450.0, 452.0, 320.0, 180.0], [300.0, 300.0, 200.0, 100.0]]
    )
    intr = intr.double()[:, None, :].requires_grad_(True)
    dist = torch.tensor(CAM.dist, dtype=torch.float64, requires_grad=True)
    uv, _ = tc.project(X, intr, dist)
    assert uv.shape == (3, 10, 2)
    uv.sum().backward()
    assert torch.isfinite(intr.grad).all() and torch.isfinite(dist.grad).all()
    assert tc.project_jacobian(X, intr, dist).shape == (3, 10, 2, 3)


def test_invalid_points_get_finite_values_and_zero_depth_gradient():
    X = torch.tensor(
        [[0.1, 0.2, 5.0], [0.1, 0.2, -5.0], [0.0, 0.0, 0.0]], dtype=torch.float64, requires_grad=True
    )
    intr, dist = tc.camera_tensors(CAM, torch.float64)
    uv, valid = tc.project(X, intr, dist)
    assert valid.tolist() == [True, False, False]
    uv.sum().backward()
    assert torch.isfinite(uv).all() and torch.isfinite(X.grad).all()
    assert (X.grad[1:, 2] == 0).all() and (X.grad[0, 2] != 0)


def test_bad_inputs():
    intr, dist = tc.camera_tensors(CAM, torch.float64)
    with pytest.raises(ValueError, match=r"^points_c must have shape \(\.\.\., 3\)"):
        tc.project(torch.zeros(5, 2, dtype=torch.float64), intr, dist)
    with pytest.raises(ValueError, match=r"^intrinsics must have shape \(\.\.\., 4\)"):
        tc.project(torch.zeros(5, 3, dtype=torch.float64), intr[:3], dist)
    with pytest.raises(ValueError, match=r"^dist must have shape \(\.\.\., 5\)"):
        tc.project(torch.zeros(5, 3, dtype=torch.float64), intr, dist[:4])
