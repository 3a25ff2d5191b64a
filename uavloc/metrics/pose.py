"""Camera pose errors and recalls as geo-localization papers report them (PixLoc, PiLoT)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavloc.errors import InputError


def camera_centres(T_cw: np.ndarray) -> np.ndarray:
    """World position [...,3] of each camera (``-R^T t``)."""
    T_cw = np.asarray(T_cw, dtype=np.float64)
    return -np.einsum("...ji,...j->...i", T_cw[..., :3, :3], T_cw[..., :3, 3])


def pose_errors(T_est: np.ndarray, T_gt: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame translation error (m, camera centres), rotation error and yaw error (deg).

    Yaw error is the heading part of the world-frame relative rotation ``R_wc_est R_wc_gt^T``
    (its ZYX yaw about the world vertical, z up), in [0, 180]; defined for nadir views too.
    """
    T_est, T_gt = np.asarray(T_est, dtype=np.float64), np.asarray(T_gt, dtype=np.float64)
    if T_est.shape != T_gt.shape or T_est.shape[-2:] != (4, 4):
        raise InputError(f"poses must both be [...,4,4], got {T_est.shape} and {T_gt.shape}")
    t_err = np.linalg.norm(camera_centres(T_est) - camera_centres(T_gt), axis=-1)
    R_rel = T_est[..., :3, :3] @ np.swapaxes(T_gt[..., :3, :3], -1, -2)
    cos = np.clip((np.trace(R_rel, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    r_err = np.degrees(np.arccos(cos))
    R_world = np.swapaxes(T_est[..., :3, :3], -1, -2) @ T_gt[..., :3, :3]  # R_wc_est R_wc_gt^T
    yaw = np.degrees(np.abs(np.arctan2(R_world[..., 1, 0], R_world[..., 0, 0])))
    return {"translation_m": t_err, "rotation_deg": r_err, "yaw_deg": yaw}


def pose_recalls(
    translation_m: np.ndarray,
    rotation_deg: np.ndarray,
    joint: Sequence[tuple[float, float]] = ((1, 1), (3, 3), (5, 5)),
    translation: Sequence[float] = (1, 3, 5),
    rotation: Sequence[float] = (1, 3, 5),
) -> dict[str, float]:
    """Joint recall at (m, deg) pairs and separate translation / rotation recalls (failures count as misses)."""
    t = np.nan_to_num(np.asarray(translation_m, dtype=np.float64), nan=np.inf)
    r = np.nan_to_num(np.asarray(rotation_deg, dtype=np.float64), nan=np.inf)
    out = {f"recall_{m:g}m_{d:g}deg": float(np.mean((t <= m) & (r <= d))) for m, d in joint}
    out.update({f"recall_{m:g}m": float(np.mean(t <= m)) for m in translation})
    out.update({f"recall_{d:g}deg": float(np.mean(r <= d)) for d in rotation})
    return out


def summarize_pose_errors(
    errors: dict[str, np.ndarray], success: np.ndarray | None = None
) -> dict[str, float]:
    """Medians, recalls and success rate of a set of frames (NaN-safe)."""
    t, r, y = errors["translation_m"], errors["rotation_deg"], errors["yaw_deg"]
    out = {
        "median_translation_m": float(np.nanmedian(t)) if np.isfinite(t).any() else float("nan"),
        "median_rotation_deg": float(np.nanmedian(r)) if np.isfinite(r).any() else float("nan"),
        "median_yaw_deg": float(np.nanmedian(y)) if np.isfinite(y).any() else float("nan"),
        "n_frames": float(len(t)),
    }
    out.update(pose_recalls(t, r))
    out["success_rate"] = float(np.mean(success)) if success is not None else float("nan")
    return out
