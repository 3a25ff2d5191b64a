"""JNGO: the batched, differentiable multi-hypothesis Levenberg-Marquardt pose optimiser of PiLoT.

papers/000 Eq. 1-3 and Algorithm 1. For every hypothesis ``T_cw`` (M per sample) and every 3D
anchor (N per sample): project, sample the query features and their spatial gradients
bilinearly, residual ``r = f_q(p) - f_ref``, weight = robust-loss derivative x valid x query
confidence x reference confidence, and accumulate the normal equations
``(J^T W J + diag(lambda)) dxi = -J^T W r``; ``T <- Exp(dxi) T`` (DESIGN.md convention: left
update, ``xi = [w, v]`` in the camera frame).

Features and their spatial gradients come from one channel-last bilinear gather per sample (the
gradient is that of the bilinear interpolant, i.e. the exact Jacobian of the sampled residual).
``J^T W J`` and ``J^T W r`` are built from per-anchor channel sums (sum gx^2, gx gy, gy^2, gx r,
gy r) and the 2x6 projection-pose Jacobian, so the N x C x 6 Jacobian never exists (DESIGN.md
cost note); a test checks this against the materialised form in float64.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from torch import Tensor, nn

from models.geometry import pose_jacobian_left, project, project_jacobian, se3_exp, split_pose

ROBUST_LOSSES = ("l2", "huber", "cauchy", "barron")


def robust_cost(
    squared: Tensor, kind: str = "huber", scale: float = 0.1, alpha: float = 0.0
) -> tuple[Tensor, Tensor]:
    """(rho(s), rho'(s)) of a squared residual norm ``s``; ``rho'`` is the IRLS weight."""
    c2 = scale * scale
    if kind == "l2":
        return squared, torch.ones_like(squared)
    if kind == "huber":
        norm = squared.clamp(min=1e-12).sqrt()
        inside = squared <= c2
        rho = torch.where(inside, squared, 2 * scale * norm - c2)
        return rho, torch.where(inside, torch.ones_like(squared), scale / norm)
    if kind == "cauchy":
        return c2 * torch.log1p(squared / c2), 1.0 / (1.0 + squared / c2)
    if kind == "barron":  # general robust loss (Barron 2019) with fixed alpha (alpha=2: l2, 0: Cauchy-like)
        if abs(alpha) < 1e-6:
            return robust_cost(squared, "cauchy", scale)
        if abs(alpha - 2.0) < 1e-6:
            return squared, torch.ones_like(squared)
        b = abs(alpha - 2.0)
        base = squared / (c2 * b) + 1.0
        rho = 2 * c2 * b / alpha * (base.pow(alpha / 2) - 1.0)
        return rho, base.pow(alpha / 2 - 1.0)
    raise ValueError(f"robust loss {kind!r} unknown; choose one of {', '.join(ROBUST_LOSSES)}")


def sample_maps(
    maps: Tensor, uv: Tensor, with_gradients: bool = False
) -> tuple[Tensor, tuple[Tensor, Tensor] | None, Tensor]:
    """Bilinear samples [B,P,K] of channel-last ``maps`` [B,H,W,K] at pixels ``uv`` [B,P,2].

    Pixel centres sit at integer coordinates; outside the image the coordinates are clamped to the
    border (as ``grid_sample(padding_mode="border", align_corners=True)``). With ``with_gradients``
    also returns d/du and d/dv of the bilinear interpolant from the same four taps: the exact
    Jacobian of what is sampled. One ``index_select`` of whole channel-last rows feeds all three;
    measured 2x faster than four gathers and ~7x faster than ``grid_sample`` plus gradient maps on CPU.
    Returns (samples, gradients or None, inside mask [B,P]).
    """
    B, height, width, K = maps.shape
    P = uv.shape[1]
    u = uv[..., 0].clamp(0, width - 1)
    v = uv[..., 1].clamp(0, height - 1)
    u0 = u.detach().floor().clamp(max=max(width - 2, 0))
    v0 = v.detach().floor().clamp(max=max(height - 2, 0))
    a, b = (u - u0)[..., None], (v - v0)[..., None]
    right, down = int(width > 1), width * int(height > 1)
    base = torch.arange(B, device=maps.device)[:, None] * (height * width) + v0.long() * width + u0.long()
    taps = torch.tensor([0, right, down, down + right], device=maps.device)
    corners = maps.reshape(B * height * width, K).index_select(0, (base[..., None] + taps).reshape(-1))
    f00, f10, f01, f11 = corners.reshape(B, P, 4, K).unbind(2)
    d_top, d_bottom = f10 - f00, f11 - f01
    top = f00 + a * d_top
    dv = f01 + a * d_bottom - top
    values = top + b * dv
    gradients = (d_top + b * (d_bottom - d_top), dv) if with_gradients else None
    inside = (uv[..., 0] >= 0) & (uv[..., 0] <= width - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= height - 1)
    return values, gradients, inside


def scale_intrinsics(intrinsics: Tensor, scale: float) -> Tensor:
    """fx, fy, cx, cy of an image resized by ``scale`` under the pixel-centre convention."""
    f = intrinsics[..., :2] * scale
    c = (intrinsics[..., 2:] + 0.5) * scale - 0.5
    return torch.cat([f, c], dim=-1)


@dataclass
class LevelInputs:
    """What one pyramid level needs: query maps, and reference features/confidences at the anchors."""

    query_features: Tensor  # [B,C,H,W], unit-norm channels
    query_confidence: Tensor  # [B,1,H,W] in (0,1)
    ref_features: Tensor  # [B,N,C] at the anchors
    ref_confidence: Tensor  # [B,N]
    intrinsics: Tensor  # [B,4] fx, fy, cx, cy at this level
    maps: Tensor = field(init=False, repr=False)  # [B,H,W,C+1] features + confidence, channel-last

    def __post_init__(self) -> None:
        self.maps = (
            torch.cat([self.query_features, self.query_confidence], dim=1).permute(0, 2, 3, 1).contiguous()
        )


@dataclass
class LMOutput:
    """Best pose per sample, its cost, the surviving hypotheses and every iterate (for the loss)."""

    T_cw: Tensor  # [B,4,4]
    cost: Tensor  # [B]
    hypotheses: Tensor  # [B,K,4,4] final poses of the kept hypotheses
    hypothesis_cost: Tensor  # [B,K]
    iterates: list[tuple[int, Tensor]] = field(default_factory=list)  # (level, T [B,M,4,4]) after each step
    valid_fraction: Tensor | None = None  # [B] share of anchors projecting into the image at the end


class JNGO(nn.Module):
    """Multi-hypothesis LM over a coarse-to-fine feature pyramid (2/3/4 iterations by default)."""

    def __init__(
        self,
        iterations: Sequence[int] = (2, 3, 4),
        robust: str = "huber",
        robust_scale: float = 0.1,
        robust_alpha: float = 0.0,
        damping_init: float | Sequence[float] = 1e-3,
        learn_damping: bool = True,
        keep_top_k: int = 4,
        min_valid_fraction: float = 0.1,
        use_confidence: bool = True,
    ):
        super().__init__()
        if robust not in ROBUST_LOSSES:
            raise ValueError(f"robust={robust!r}: choose one of {', '.join(ROBUST_LOSSES)}")
        self.iterations = tuple(int(i) for i in iterations)
        self.robust, self.robust_scale, self.robust_alpha = robust, float(robust_scale), float(robust_alpha)
        damping = torch.as_tensor(damping_init, dtype=torch.float32).expand(6).clone()
        if torch.any(damping <= 0):
            raise ValueError(f"damping_init must be positive, got {damping.tolist()}")
        # One damping per DoF (rotation x3, translation x3), log-parametrised so it stays positive.
        self.log_damping = nn.Parameter(damping.log(), requires_grad=learn_damping)
        self.keep_top_k = int(keep_top_k)
        self.min_valid_fraction = float(min_valid_fraction)
        self.use_confidence = use_confidence

    def _residuals(self, level: LevelInputs, anchors: Tensor, T: Tensor, with_gradients: bool):
        """Camera points, pixels, samples and weights of every (hypothesis, anchor) pair."""
        B, M = T.shape[:2]
        N, C = anchors.shape[1], level.ref_features.shape[-1]
        R, t = split_pose(T)
        points_c = anchors[:, None] @ R.transpose(-1, -2) + t[:, :, None, :]  # [B,M,N,3]
        uv, front = project(points_c, level.intrinsics[:, None, None, :])
        samples, gradients, inside = sample_maps(level.maps, uv.reshape(B, M * N, 2), with_gradients)
        samples = samples.reshape(B, M, N, C + 1)
        inside = inside.reshape(B, M, N)
        fq, confidence = samples[..., :C], samples[..., C]
        residual = fq - level.ref_features[:, None]
        squared = (residual * residual).sum(-1)
        rho, w_robust = robust_cost(squared, self.robust, self.robust_scale, self.robust_alpha)
        valid = (front & inside).to(residual.dtype)
        support = valid * (confidence * level.ref_confidence[:, None] if self.use_confidence else 1.0)
        grads = None
        if gradients is not None:
            grads = tuple(g.reshape(B, M, N, C + 1)[..., :C] for g in gradients)
        return points_c, residual, grads, rho, w_robust * support, support, valid

    def cost(self, level: LevelInputs, anchors: Tensor, T: Tensor) -> tuple[Tensor, Tensor]:
        """Weighted mean robust cost [B,M] (inf below ``min_valid_fraction`` valid anchors) and valid share."""
        _, _, _, rho, _, support, valid = self._residuals(level, anchors, T, with_gradients=False)
        fraction = valid.mean(-1)
        cost = (support * rho).sum(-1) / support.sum(-1).clamp(min=1e-9)
        return torch.where(
            fraction >= self.min_valid_fraction, cost, torch.full_like(cost, math.inf)
        ), fraction

    def normal_equations(self, level: LevelInputs, anchors: Tensor, T: Tensor) -> tuple[Tensor, Tensor]:
        """``H = J^T W J`` [B,M,6,6] and ``g = J^T W r`` [B,M,6] without materialising J."""
        points_c, residual, (gx, gy), _, weight, _, _ = self._residuals(
            level, anchors, T, with_gradients=True
        )
        axx, axy, ayy = (gx * gx).sum(-1), (gx * gy).sum(-1), (gy * gy).sum(-1)
        bx, by = (gx * residual).sum(-1), (gy * residual).sum(-1)
        J = project_jacobian(points_c, level.intrinsics[:, None, None, :]) @ pose_jacobian_left(
            points_c
        )  # [B,M,N,2,6]
        ju, jv = J[..., 0, :], J[..., 1, :]
        # H = sum_n [ju jv] (w A_n) [ju jv]^T as one batched matmul over the stacked 2N rows.
        rows = torch.cat([ju, jv], dim=2)  # [B,M,2N,6]
        lu = weight[..., None] * (axx[..., None] * ju + axy[..., None] * jv)
        lv = weight[..., None] * (axy[..., None] * ju + ayy[..., None] * jv)
        H = rows.transpose(-1, -2) @ torch.cat([lu, lv], dim=2)
        g = (rows.transpose(-1, -2) @ torch.cat([weight * bx, weight * by], dim=2)[..., None])[..., 0]
        return H, g

    def solve(self, H: Tensor, g: Tensor) -> Tensor:
        """Damped step ``-(H + diag(lambda))^-1 g`` by Cholesky; a singular system gets a zero step."""
        damping = self.log_damping.exp().to(H.dtype)
        eye = torch.eye(6, dtype=H.dtype, device=H.device)
        A = H + torch.diag_embed(damping.expand_as(g)) + 1e-9 * eye
        L, info = torch.linalg.cholesky_ex(A)
        ok = (info == 0) & torch.isfinite(g).all(-1)
        L = torch.where(ok[..., None, None], L, eye.expand_as(L))
        delta = -torch.cholesky_solve(torch.where(ok[..., None], g, torch.zeros_like(g))[..., None], L)[
            ..., 0
        ]
        return torch.where(ok[..., None], delta, torch.zeros_like(delta))

    def step(self, level: LevelInputs, anchors: Tensor, T: Tensor) -> Tensor:
        """One LM iteration for all hypotheses: ``T <- Exp(dxi) T``."""
        H, g = self.normal_equations(level, anchors, T)
        return se3_exp(self.solve(H, g)) @ T

    def forward(self, levels: Sequence[LevelInputs], anchors: Tensor, T_init: Tensor) -> LMOutput:
        """Refine hypotheses ``T_init`` [B,M,4,4] over ``levels`` (coarse to fine); anchors [B,N,3]."""
        if len(levels) != len(self.iterations):
            raise ValueError(f"{len(levels)} pyramid levels but iterations={self.iterations}")
        T, iterates = T_init, []
        for index, (level, count) in enumerate(zip(levels, self.iterations)):
            for _ in range(count):
                T = self.step(level, anchors, T)
                iterates.append((index, T))
            if index == 0 and T.shape[1] > self.keep_top_k:  # prune after the coarse level
                cost, _ = self.cost(level, anchors, T)
                keep = cost.topk(self.keep_top_k, dim=1, largest=False).indices
                T = torch.gather(T, 1, keep[..., None, None].expand(-1, -1, 4, 4))
        cost, fraction = self.cost(levels[-1], anchors, T)
        best = cost.argmin(1)
        pick = best[:, None, None, None].expand(-1, 1, 4, 4)
        return LMOutput(
            T_cw=torch.gather(T, 1, pick)[:, 0],
            cost=cost.gather(1, best[:, None])[:, 0],
            hypotheses=T,
            hypothesis_cost=cost,
            iterates=iterates,
            valid_fraction=fraction.gather(1, best[:, None])[:, 0],
        )
