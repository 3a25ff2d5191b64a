"""Pose hypotheses and 3D anchors for the runtime JNGO (numpy twins of ``models/pose_sampling.py``).

Tests hold these equal to the torch versions; the runtime cannot import torch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from uavloc.geometry.rotations import so3_exp
from uavloc.metrics.pose import camera_centres


def _axis_rotation(axis: int, angles: np.ndarray) -> np.ndarray:
    rotvec = np.zeros(angles.shape + (3,))
    rotvec[..., axis] = angles
    return so3_exp(rotvec)


def rotation_aware_hypotheses(
    T_prior: np.ndarray,
    yaw_offsets_deg: Sequence[float] = (0.0,),
    pitch_offsets_deg: Sequence[float] = (0.0,),
    translation_offsets_m: Sequence[Sequence[float]] = ((0.0, 0.0, 0.0),),
) -> np.ndarray:
    """Hypotheses [M,4,4] around ``T_prior`` [4,4] (world->camera, world ENU, z up).

    Yaw turns the camera about the world vertical through its centre, pitch about its own x axis,
    translations move the centre in the world frame; M = yaw x pitch x translation, prior first.
    """
    yaw = np.radians(np.asarray(yaw_offsets_deg, dtype=np.float64).reshape(-1))
    pitch = np.radians(np.asarray(pitch_offsets_deg, dtype=np.float64).reshape(-1))
    shift = np.asarray(translation_offsets_m, dtype=np.float64).reshape(-1, 3)
    yy, pp, ss = np.meshgrid(np.arange(len(yaw)), np.arange(len(pitch)), np.arange(len(shift)), indexing="ij")
    yaw, pitch, shift = yaw[yy.ravel()], pitch[pp.ravel()], shift[ss.ravel()]
    R, t = T_prior[:3, :3], T_prior[:3, 3]
    centre = -R.T @ t
    R_new = _axis_rotation(0, pitch) @ R[None] @ np.swapaxes(_axis_rotation(2, yaw), -1, -2)
    centre_new = centre[None] + shift
    T = np.zeros((len(yaw), 4, 4))
    T[:, :3, :3] = R_new
    T[:, :3, 3] = -np.einsum("mij,mj->mi", R_new, centre_new)
    T[:, 3, 3] = 1.0
    return T


def gradient_magnitude(image: np.ndarray) -> np.ndarray:
    """|grad| of the grey image [H,W] (central differences): anchors favour texture, which constrains the pose."""
    grey = np.asarray(image, dtype=np.float32).mean(-1) if image.ndim == 3 else np.asarray(image, np.float32)
    gx = np.zeros_like(grey)
    gy = np.zeros_like(grey)
    gx[:, 1:-1] = grey[:, 2:] - grey[:, :-2]
    gy[1:-1] = grey[2:] - grey[:-2]
    return np.sqrt(gx * gx + gy * gy)


def sample_anchors(
    depth: np.ndarray,
    K: np.ndarray,
    T_cw: np.ndarray,
    n: int,
    rng: np.random.Generator,
    weights: np.ndarray | None = None,
    border: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """N reference pixels with valid depth (drawn ~ ``weights``), lifted to world points [N,3].

    Returns (points_w [N,3], pixels [N,2]); fewer than N points when fewer valid pixels exist,
    and none when the reference has no depth (sky, or a view off the map).
    """
    H, W = depth.shape
    ok = np.isfinite(depth) & (depth > 0)
    ok[:border], ok[H - border :], ok[:, :border], ok[:, W - border :] = False, False, False, False
    w = ok.astype(np.float64)
    if weights is not None:
        w *= np.asarray(weights, dtype=np.float64) + 1e-6
    flat = w.ravel()
    total = flat.sum()
    if total <= 0:
        return np.zeros((0, 3)), np.zeros((0, 2))
    index = rng.choice(flat.size, size=int(n), replace=True, p=flat / total)
    u, v = (index % W).astype(np.float64), (index // W).astype(np.float64)
    z = depth.ravel()[index].astype(np.float64)
    xn = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    points_c = xn * z[:, None]
    points_w = (points_c - T_cw[:3, 3]) @ T_cw[:3, :3]  # R^T (p - t), row-vector form
    return points_w, np.stack([u, v], -1)


def recenter_pose(T_cw: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Poses [...,4,4] in the frame whose origin is world point ``origin``: ``T' (P - o) = T P``."""
    T = np.array(T_cw, dtype=np.float64, copy=True)
    T[..., :3, 3] = T[..., :3, 3] + np.einsum("...ij,j->...i", T[..., :3, :3], origin)
    return T


def uncenter_pose(T_recentred: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Inverse of :func:`recenter_pose`."""
    T = np.array(T_recentred, dtype=np.float64, copy=True)
    T[..., :3, 3] = T[..., :3, 3] - np.einsum("...ij,j->...i", T[..., :3, :3], origin)
    return T


def prior_gate(T_prior: np.ndarray, max_m: float, max_deg: float) -> Callable[[np.ndarray], np.ndarray]:
    """``admissible(T [M,4,4]) -> bool [M]``: camera centre within ``max_m`` and rotation within
    ``max_deg`` of ``T_prior`` (both in the same, possibly re-centred, world frame)."""
    centre = camera_centres(T_prior)
    cos_min = np.cos(np.radians(max_deg))

    def admissible(T: np.ndarray) -> np.ndarray:
        cos = (np.einsum("mij,ij->m", T[:, :3, :3], T_prior[:3, :3]) - 1.0) / 2.0  # trace(R R_prior^T)
        return (np.linalg.norm(camera_centres(T) - centre, axis=1) <= max_m) & (cos >= cos_min)

    return admissible


def mean_reprojection_distance(
    T_ref: np.ndarray, T: np.ndarray, points: np.ndarray, intrinsics: np.ndarray
) -> np.ndarray:
    """Per pose of ``T`` [M,4,4], the mean pixel distance between ``points`` [N,3] projected with it
    and with ``T_ref`` (``intrinsics`` fx, fy, cx, cy); points behind either camera are left out.

    A pose difference in the units that matter to the image: at 500 m a few metres along the optical
    axis move the anchors less than one metre does at 50 m.
    """
    poses = np.concatenate([np.asarray(T_ref, np.float64)[None], np.asarray(T, np.float64)])
    pc = np.einsum("mij,nj->mni", poses[:, :3, :3], points) + poses[:, None, :3, 3]
    z = pc[..., 2]
    fx, fy = intrinsics[0], intrinsics[1]
    uv = np.stack([fx * pc[..., 0], fy * pc[..., 1]], -1) / np.maximum(z, 1e-6)[..., None]
    front = (z[1:] > 1e-6) & (z[:1] > 1e-6)
    dist = np.linalg.norm(uv[1:] - uv[:1], axis=-1)
    count = front.sum(-1)
    return np.where(count > 0, (dist * front).sum(-1) / np.maximum(count, 1), np.inf)
