"""JNGO against independent references: the materialised Jacobian, autograd, the robust-loss derivative,
and convergence to the true pose on a noise-free synthetic pair."""

from __future__ import annotations

import math

import pytest
import torch

from models.geometry import project, se3_exp, split_pose
from models.lm import JNGO, LevelInputs, robust_cost, sample_maps, scale_intrinsics
from models.pose_sampling import recenter, rotation_aware_hypotheses, sample_anchors


@pytest.fixture(autouse=True)
def float64_default():
    """These checks compare to 1e-12: run them in float64, and restore the default afterwards."""
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


def look_down_pose(centre, yaw=0.0, pitch_below_horizon=math.pi / 3) -> torch.Tensor:
    """T_cw of a camera at ``centre`` (ENU) looking along heading ``yaw`` tilted down by ``pitch``."""
    # camera axes in world: z forward, x right, y down
    forward = torch.tensor(
        [
            math.sin(yaw) * math.cos(pitch_below_horizon),
            math.cos(yaw) * math.cos(pitch_below_horizon),
            -math.sin(pitch_below_horizon),
        ]
    )
    right = torch.tensor([math.cos(yaw), -math.sin(yaw), 0.0])
    down = torch.linalg.cross(forward, right)
    R_wc = torch.stack([right, down, forward], dim=1)
    T = torch.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ torch.as_tensor(centre, dtype=torch.float64)
    return T


class FeatureField:
    """A smooth C-channel feature field on the ground plane z = 0 (wavelengths tens of metres)."""

    def __init__(self, channels: int = 8, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.freq = (torch.rand(channels, 2, generator=g) - 0.5) * 2 * (2 * math.pi / 60.0)
        self.phase = torch.rand(channels, generator=g) * 2 * math.pi

    def __call__(self, xy: torch.Tensor) -> torch.Tensor:
        f = torch.sin(xy @ self.freq.T + self.phase)
        return f / f.norm(dim=-1, keepdim=True).clamp(min=1e-9)

    def render(self, T_cw: torch.Tensor, intrinsics: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """Feature image [1,C,H,W] of the plane seen by ``T_cw`` (ray-plane intersection per pixel)."""
        H, W = size
        v, u = torch.meshgrid(
            torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij"
        )
        rays_c = torch.stack(
            [(u - intrinsics[2]) / intrinsics[0], (v - intrinsics[3]) / intrinsics[1], torch.ones_like(u)], -1
        )
        R, t = T_cw[:3, :3], T_cw[:3, 3]
        centre = -R.T @ t
        rays_w = rays_c @ R  # R^T ray
        s = -centre[2] / rays_w[..., 2]
        xy = centre[:2] + s[..., None] * rays_w[..., :2]
        return self(xy).permute(2, 0, 1)[None]


def synthetic_levels(T_true, K_full, size, field):
    levels = []
    for scale in (0.25, 0.5, 1.0):
        K = scale_intrinsics(K_full, scale)
        hw = (int(size[0] * scale), int(size[1] * scale))
        feats = field.render(T_true, K, hw)
        levels.append((feats, torch.ones(1, 1, *hw), K))
    return levels


def make_problem(seed=0, n=300, altitude=300.0):
    field = FeatureField(seed=seed)
    size = (128, 128)
    K_full = torch.tensor([110.0, 105.0, 63.5, 60.0])
    T_true = look_down_pose([10.0, -20.0, altitude], yaw=0.3)
    # anchors: ground points seen by the true camera
    depth = torch.zeros(1, *size)
    g = torch.Generator().manual_seed(seed)
    rays = field.render  # noqa: F841 (documentation of intent)
    v, u = torch.meshgrid(
        torch.arange(size[0], dtype=torch.float64), torch.arange(size[1], dtype=torch.float64), indexing="ij"
    )
    R, t = T_true[:3, :3], T_true[:3, 3]
    rays_c = torch.stack([(u - K_full[2]) / K_full[0], (v - K_full[3]) / K_full[1], torch.ones_like(u)], -1)
    rays_w = rays_c @ R
    centre = -R.T @ t
    depth[0] = -centre[2] / rays_w[..., 2]  # z-depth of the plane (ray z component is 1 in camera frame)
    anchors, _, valid = sample_anchors(depth, K_full[None], T_true[None], n, generator=g)
    assert valid.all()
    levels = []
    for feats, conf, K in synthetic_levels(T_true, K_full, size, field):
        ref = field(anchors[0, :, :2])[None]
        levels.append(LevelInputs(feats, conf, ref, torch.ones(1, n), K[None]))
    return levels, anchors, T_true


def pose_error(T_a, T_b):
    R = T_a[..., :3, :3] @ T_b[..., :3, :3].transpose(-1, -2)
    angle = torch.arccos(((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1))
    c_a = -(T_a[..., :3, :3].transpose(-1, -2) @ T_a[..., :3, 3:])[..., 0]
    c_b = -(T_b[..., :3, :3].transpose(-1, -2) @ T_b[..., :3, 3:])[..., 0]
    return (c_a - c_b).norm(dim=-1), torch.rad2deg(angle)


def test_robust_weight_is_the_derivative_of_the_cost():
    s = torch.linspace(1e-4, 0.5, 200, requires_grad=True)
    for kind, alpha in (("l2", 0.0), ("huber", 0.0), ("cauchy", 0.0), ("barron", 1.0), ("barron", -2.0)):
        rho, w = robust_cost(s, kind, 0.1, alpha)
        (grad,) = torch.autograd.grad(rho.sum(), s)
        torch.testing.assert_close(grad, w, rtol=1e-9, atol=1e-12, msg=kind)


def test_factored_normal_equations_equal_the_materialised_jacobian():
    levels, anchors, T_true = make_problem()
    lm = JNGO(robust="cauchy")
    T = rotation_aware_hypotheses(T_true[None], (0.0, 2.0), (0.0, -1.5), ((0, 0, 0), (2.0, -1.0, 3.0)))
    level = levels[1]
    H, g = lm.normal_equations(level, anchors, T)
    points_c, residual, (gx, gy), _, weight, _, _ = lm._residuals(level, anchors, T, with_gradients=True)
    from models.geometry import pose_jacobian_left, project_jacobian

    J2 = project_jacobian(points_c, level.intrinsics[:, None, None, :]) @ pose_jacobian_left(
        points_c
    )  # [B,M,N,2,6]
    J = torch.stack([gx, gy], -1) @ J2  # [B,M,N,C,6]: the full C x 6 Jacobian per anchor
    H_ref = torch.einsum("bmn,bmnci,bmncj->bmij", weight, J, J)
    g_ref = torch.einsum("bmn,bmnci,bmnc->bmi", weight, J, residual)
    torch.testing.assert_close(H, H_ref, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(g, g_ref, rtol=1e-12, atol=1e-12)


def test_gradient_equals_autograd_on_a_linear_feature_map():
    """With features linear in the pixel, central differences are exact: g must equal d(0.5 sum w r^2)/d xi."""
    H_img, W_img, C, N = 40, 48, 4, 60
    gen = torch.Generator().manual_seed(3)
    coef = torch.randn(C, 3, generator=gen) * 0.05
    v, u = torch.meshgrid(
        torch.arange(H_img, dtype=torch.float64), torch.arange(W_img, dtype=torch.float64), indexing="ij"
    )
    feats = (coef[:, 0, None, None] * u + coef[:, 1, None, None] * v + coef[:, 2, None, None])[None]
    K = torch.tensor([[50.0, 52.0, 23.5, 19.5]])
    T = look_down_pose([0.0, 0.0, 50.0], pitch_below_horizon=math.radians(85))[None, None]
    anchors = torch.cat([torch.rand(1, N, 2, generator=gen) * 16 - 8, torch.zeros(1, N, 1)], -1)
    level = LevelInputs(
        feats, torch.ones(1, 1, H_img, W_img), torch.randn(1, N, C, generator=gen) * 0.1, torch.ones(1, N), K
    )
    lm = JNGO(robust="l2")
    _, g = lm.normal_equations(level, anchors, T)

    xi = torch.zeros(6, requires_grad=True)
    T_xi = se3_exp(xi)[None, None] @ T
    R, t = split_pose(T_xi)
    points_c = anchors[:, None] @ R.transpose(-1, -2) + t[:, :, None, :]
    uv, _ = project(points_c, K[:, None, None, :])
    fq, _, inside = sample_maps(feats.permute(0, 2, 3, 1), uv.reshape(1, -1, 2))
    assert inside.all()
    r = fq.reshape(1, 1, N, C) - level.ref_features[:, None]
    (grad,) = torch.autograd.grad(0.5 * (r * r).sum(), xi)
    torch.testing.assert_close(g[0, 0], grad, rtol=1e-9, atol=1e-10)


def test_converges_to_the_true_pose_from_inside_the_table2_basin():
    levels, anchors, T_true = make_problem()
    origin, anchors_c, (T_true_c,) = recenter(anchors, T_true[None])
    # Perturb within papers/000 Table 2: yaw 3 deg, pitch 2 deg, roll 2 deg, translation (4, -5, 5) m.
    perturb = torch.tensor([math.radians(2.0), math.radians(2.0), math.radians(3.0), 4.0, -5.0, 5.0])
    T0 = se3_exp(perturb) @ T_true_c
    lm = JNGO(iterations=(6, 6, 6), robust="cauchy", robust_scale=0.3, damping_init=1e-4, keep_top_k=1)
    out = lm(levels, anchors_c, T0[:, None])
    t0, r0 = pose_error(T0, T_true_c)
    t1, r1 = pose_error(out.T_cw, T_true_c)
    assert t0.item() > 5 and r0.item() > 3
    assert t1.item() < 0.05 and r1.item() < 0.01, (t1.item(), r1.item())


def test_hypotheses_rescue_a_start_outside_the_single_basin():
    levels, anchors, T_true = make_problem(seed=1)
    _, anchors_c, (T_true_c,) = recenter(anchors, T_true[None])
    yaw_err = torch.tensor([0.0, 0.0, math.radians(16.0), 0.0, 0.0, 0.0])
    T0 = se3_exp(yaw_err) @ T_true_c
    single = JNGO(iterations=(2, 3, 4), robust="cauchy", robust_scale=0.3, damping_init=1e-4)(
        levels, anchors_c, T0[:, None]
    )
    hyps = rotation_aware_hypotheses(
        T0, yaw_offsets_deg=(0, -4, 4, -8, 8, -12, 12, -16, 16), pitch_offsets_deg=(0, -3, 3)
    )
    multi = JNGO(iterations=(2, 3, 4), robust="cauchy", robust_scale=0.3, damping_init=1e-4, keep_top_k=4)(
        levels, anchors_c, hyps
    )
    _, r_single = pose_error(single.T_cw, T_true_c)
    t_multi, r_multi = pose_error(multi.T_cw, T_true_c)
    assert r_multi.item() < 0.2 and t_multi.item() < 1.0, (t_multi.item(), r_multi.item())
    assert multi.cost.item() <= single.cost.item() + 1e-12
    assert r_single.item() > 2.0  # a single hypothesis is lost at 16 deg of yaw


def test_no_valid_anchor_gives_a_zero_step_not_nan():
    levels, anchors, T_true = make_problem()
    far = anchors + torch.tensor([1e6, 0.0, 0.0])  # nothing projects into the image
    lm = JNGO()
    T = T_true[None, None].clone()
    T_new = lm.step(levels[2], far, T)
    assert torch.isfinite(T_new).all() and torch.allclose(T_new, T)
    cost, fraction = lm.cost(levels[2], far, T)
    assert torch.isinf(cost).all() and (fraction == 0).all()


def test_unrolled_lm_is_differentiable_in_features_and_damping():
    levels, anchors, T_true = make_problem()
    _, anchors_c, (T_true_c,) = recenter(anchors, T_true[None])
    feats = levels[2].query_features.clone().requires_grad_(True)
    levels[2] = LevelInputs(
        feats,
        levels[2].query_confidence,
        levels[2].ref_features,
        levels[2].ref_confidence,
        levels[2].intrinsics,
    )
    lm = JNGO(iterations=(1, 1, 2))
    T0 = se3_exp(torch.tensor([0.01, 0.0, 0.01, 1.0, 1.0, 0.0])) @ T_true_c
    out = lm(levels, anchors_c, T0[:, None])
    loss = (out.T_cw - T_true_c).square().sum()
    loss.backward()
    assert torch.isfinite(feats.grad).all() and feats.grad.abs().sum() > 0
    assert torch.isfinite(lm.log_damping.grad).all()


def test_rotation_aware_hypotheses_keep_the_centre_and_rotate_about_the_right_axes():
    T = look_down_pose([5.0, 6.0, 400.0], yaw=0.4)[None]
    hyps = rotation_aware_hypotheses(T, (0.0, 5.0), (0.0, -3.0), ((0, 0, 0), (1.0, 2.0, 3.0)))
    assert hyps.shape == (1, 8, 4, 4)
    centre = lambda X: -(X[..., :3, :3].transpose(-1, -2) @ X[..., :3, 3:])[..., 0]  # noqa: E731
    torch.testing.assert_close(centre(hyps[0, 0]), centre(T[0]))
    torch.testing.assert_close(centre(hyps[0, 1]), centre(T[0]) + torch.tensor([1.0, 2.0, 3.0]))
    # index 4 = yaw +5 deg, pitch 0: R_wc' = Rz(5 deg) R_wc
    Rz = se3_exp(torch.tensor([0, 0, math.radians(5.0), 0, 0, 0]))[:3, :3]
    torch.testing.assert_close(hyps[0, 4, :3, :3].T, Rz @ T[0, :3, :3].T)
    # index 2 = yaw 0, pitch -3 deg: R_cw' = Rx(-3 deg) R_cw
    Rx = se3_exp(torch.tensor([math.radians(-3.0), 0, 0, 0, 0, 0]))[:3, :3]
    torch.testing.assert_close(hyps[0, 2, :3, :3], Rx @ T[0, :3, :3])


def test_anchors_reproject_to_their_pixels_and_recentering_preserves_projection():
    depth = torch.rand(2, 30, 40) * 100 + 200
    depth[0, :10] = 0  # no depth there
    K = torch.tensor([[60.0, 61.0, 19.5, 14.5]]).expand(2, 4)
    T = torch.stack([look_down_pose([1e5, 2e5, 300.0]), look_down_pose([-3e4, 5e3, 500.0], yaw=1.0)])
    points, pixels, valid = sample_anchors(depth, K, T, 50, generator=torch.Generator().manual_seed(0))
    assert valid.all() and (pixels[0, :, 1] >= 10).all()
    R, t = split_pose(T)
    uv, _ = project(points @ R.transpose(-1, -2) + t[:, None], K[:, None])
    torch.testing.assert_close(uv, pixels, rtol=0, atol=1e-6)
    origin, shifted, (T_new,) = recenter(points, T)
    R2, t2 = split_pose(T_new)
    torch.testing.assert_close(
        shifted @ R2.transpose(-1, -2) + t2[:, None], points @ R.transpose(-1, -2) + t[:, None]
    )
    assert shifted.abs().max() < 1e3 < origin.abs().max()


def test_channel_last_sampling_equals_grid_sample():
    gen = torch.Generator().manual_seed(5)
    maps = torch.randn(2, 7, 9, 11, generator=gen, requires_grad=True)
    uv = torch.rand(2, 300, 2, generator=gen) * torch.tensor([13.0, 11.0]) - 1.0  # some outside the image
    got, (du, dv), inside = sample_maps(maps.permute(0, 2, 3, 1), uv, with_gradients=True)
    grid = (uv * torch.tensor([2.0 / 10, 2.0 / 8]) - 1).unsqueeze(2)
    want = torch.nn.functional.grid_sample(
        maps, grid, mode="bilinear", padding_mode="border", align_corners=True
    )
    torch.testing.assert_close(got, want[..., 0].transpose(1, 2), rtol=1e-12, atol=1e-12)
    assert inside.float().mean() < 1.0
    # The returned gradients are those of the interpolant: compare with autograd w.r.t. uv (inside only).
    uv_var = uv.clone().requires_grad_(True)
    values, _, _ = sample_maps(maps.detach().permute(0, 2, 3, 1), uv_var)
    weights = torch.randn(values.shape, generator=gen)
    (g_uv,) = torch.autograd.grad((values * weights).sum(), uv_var)
    torch.testing.assert_close(
        g_uv[..., 0][inside], (du.detach() * weights).sum(-1)[inside], rtol=1e-10, atol=1e-10
    )
    torch.testing.assert_close(
        g_uv[..., 1][inside], (dv.detach() * weights).sum(-1)[inside], rtol=1e-10, atol=1e-10
    )
    got.sum().backward()
    assert torch.isfinite(maps.grad).all()


@pytest.mark.parametrize("bad", [dict(robust="hubr"), dict(damping_init=-1.0)])
def test_bad_configuration(bad):
    with pytest.raises(ValueError):
        JNGO(**bad)
