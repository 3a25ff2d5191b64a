"""Pose hypotheses and 3D anchors for JNGO (PiLoT): rotation-aware sampling, anchor lifting, re-centring."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from models.geometry import so3_exp, split_pose, unproject


def _axis_rotation(axis: int, angles: Tensor) -> Tensor:
    rotvec = torch.zeros(angles.shape + (3,), dtype=angles.dtype, device=angles.device)
    rotvec[..., axis] = angles
    return so3_exp(rotvec)


def rotation_aware_hypotheses(
    T_prior: Tensor,
    yaw_offsets_deg: Sequence[float] = (0.0,),
    pitch_offsets_deg: Sequence[float] = (0.0,),
    translation_offsets_m: Sequence[Sequence[float]] = ((0.0, 0.0, 0.0),),
) -> Tensor:
    """Hypotheses [B,M,4,4] around ``T_prior`` [B,4,4] (world->camera, world = ENU, z up).

    Yaw turns the camera about the world vertical through its centre, pitch about the camera's own
    x axis (tilting the view up/down), and translation offsets move the camera centre in the world
    frame; M = len(yaw) x len(pitch) x len(translations), the unperturbed prior first when all
    lists start with zero. The yaw/pitch spread is what widens the basin beyond Table 2's limits.
    """
    dtype, device = T_prior.dtype, T_prior.device
    yaw = torch.tensor([math.radians(a) for a in yaw_offsets_deg], dtype=dtype, device=device)
    pitch = torch.tensor([math.radians(a) for a in pitch_offsets_deg], dtype=dtype, device=device)
    shift = torch.tensor([list(s) for s in translation_offsets_m], dtype=dtype, device=device).reshape(-1, 3)
    yy, pp, ss = torch.meshgrid(
        torch.arange(len(yaw), device=device),
        torch.arange(len(pitch), device=device),
        torch.arange(len(shift), device=device),
        indexing="ij",
    )
    yaw, pitch, shift = yaw[yy.flatten()], pitch[pp.flatten()], shift[ss.flatten()]  # [M], [M], [M,3]
    R, t = split_pose(T_prior)  # [B,3,3], [B,3]
    centre = -(R.transpose(-1, -2) @ t[..., None])[..., 0]  # [B,3]
    # R_cw' = Rx(pitch) R_cw Rz(yaw)^T  (yaw about world z, pitch about camera x)
    R_new = _axis_rotation(0, pitch)[None] @ R[:, None] @ _axis_rotation(2, yaw).transpose(-1, -2)[None]
    centre_new = centre[:, None] + shift[None]
    t_new = -(R_new @ centre_new[..., None])[..., 0]
    T = torch.zeros(R_new.shape[:-2] + (4, 4), dtype=dtype, device=device)
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R_new, t_new, 1.0
    return T


def sample_anchors(
    depth: Tensor,
    intrinsics: Tensor,
    T_cw: Tensor,
    n: int,
    weights: Tensor | None = None,
    generator: torch.Generator | None = None,
    border: int = 2,
) -> tuple[Tensor, Tensor, Tensor]:
    """N reference pixels with valid depth (drawn ~ ``weights``, e.g. gradient magnitude), lifted to world.

    depth [B,H,W] metres (0/NaN = none), intrinsics [B,4], T_cw [B,4,4]. Returns (points_w [B,N,3],
    pixels [B,N,2], valid [B,N]); a sample with too few valid pixels gets valid=False anchors.
    """
    B, H, W = depth.shape
    ok = torch.isfinite(depth) & (depth > 0)
    ok[:, :border], ok[:, H - border :], ok[:, :, :border], ok[:, :, W - border :] = (
        False,
        False,
        False,
        False,
    )
    w = ok.to(depth.dtype) if weights is None else ok.to(depth.dtype) * (weights.to(depth.dtype) + 1e-6)
    flat = w.reshape(B, -1)
    empty = flat.sum(-1) <= 0
    flat = torch.where(empty[:, None], torch.ones_like(flat), flat)
    index = torch.multinomial(flat, n, replacement=True, generator=generator)  # [B,N]
    u = (index % W).to(depth.dtype)
    v = torch.div(index, W, rounding_mode="floor").to(depth.dtype)
    pixels = torch.stack([u, v], dim=-1)
    z = torch.nan_to_num(depth.reshape(B, -1).gather(1, index), nan=0.0)
    points_c = unproject(pixels, z, intrinsics[:, None, :])
    R, t = split_pose(T_cw)
    points_w = (points_c - t[:, None, :]) @ R  # R^T (p - t), row-vector form
    valid = ok.reshape(B, -1).gather(1, index) & ~empty[:, None]
    return points_w, pixels, valid


def recenter(points_w: Tensor, *poses: Tensor) -> tuple[Tensor, Tensor, list[Tensor]]:
    """Shift the world origin to the anchors' mean so float32 keeps centimetres at ENU/ECEF magnitudes.

    points_w [B,N,3] and poses [B,...,4,4] (T_cw) are converted in float64; returns (origin [B,3],
    points [B,N,3], poses) in the new frame, where ``T' (P - o) = T P``.
    """
    points64 = points_w.double()
    origin = points64.mean(1)
    shifted = points64 - origin[:, None]
    out = []
    for T in poses:
        T64 = T.double().clone()
        extra = T64.ndim - 3
        o = origin.reshape(origin.shape[:1] + (1,) * extra + (3, 1))
        T64[..., :3, 3] = T64[..., :3, 3] + (T64[..., :3, :3] @ o)[..., 0]
        out.append(T64)
    return origin, shifted, out
