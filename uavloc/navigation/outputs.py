"""Writing a navigation run: trajectory (EuRoC ground-truth layout), per-frame diagnostics CSV, a
summary JSON, and the thesis's Fig. 3.20-3.23 style plots when matplotlib is installed (optional:
the runtime never needs it)."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from uavloc.imu.euroc import GroundTruth, write_euroc_groundtruth
from uavloc.io_atomic import write_json_atomic, write_text_atomic

from .pipeline import DIAG_FIELDS, NavigationResult

__all__ = ["write_run", "plot_run"]


def write_run(out: str | os.PathLike, res: NavigationResult, t0_ns: int, summary: dict) -> dict[str, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_ns = int(t0_ns) + np.round(res.t * 1e9).astype(np.int64)
    paths = {
        "trajectory": write_euroc_groundtruth(
            out / "trajectory.csv", GroundTruth(t_ns, res.p, res.q, res.v, res.bg, res.ba)
        )
    }
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(DIAG_FIELDS), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in res.diagnostics:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    paths["diagnostics"] = out / "diagnostics.csv"
    write_text_atomic(paths["diagnostics"], buf.getvalue())
    paths["summary"] = out / "summary.json"
    write_json_atomic(paths["summary"], _jsonable(summary))
    return paths


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if not isinstance(v, np.ndarray) or v.size < 64}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, float)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def plot_run(
    out: str | os.PathLike, res: NavigationResult, gt_p: np.ndarray | None, dr_p: np.ndarray | None = None
) -> list[Path]:
    """Fig. 3.20 (3D and x-y), 3.22 (per-axis with update marks), 3.23 (per-axis and position error).

    Returns the PNGs written; an empty list when matplotlib is not installed.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    t, p = res.t, res.p
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*p.T, label="estimate (EKF)")
    if gt_p is not None:
        ax.plot(*gt_p.T, label="ground truth")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_zlabel("z [m]")
    ax.legend()
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(p[:, 0], p[:, 1], label="estimate (EKF)")
    if gt_p is not None:
        ax2.plot(gt_p[:, 0], gt_p[:, 1], label="ground truth")
    if dr_p is not None:
        lim = np.c_[gt_p.min(0) - 1, gt_p.max(0) + 1] if gt_p is not None else None
        ax2.plot(dr_p[:, 0], dr_p[:, 1], ":", label="IMU only")
        if lim is not None:
            ax2.set_xlim(lim[0]), ax2.set_ylim(lim[1])
    ax2.set_aspect("equal"), ax2.set_xlabel("x [m]"), ax2.set_ylabel("y [m]"), ax2.legend()
    files.append(out / "trajectory_3d_xy.png")
    fig.tight_layout(), fig.savefig(files[-1], dpi=110), plt.close(fig)

    upd = np.array([r["t"] for r in res.diagnostics if r.get("accepted")])
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i, name in enumerate("xyz"):
        axes[i].plot(t, p[:, i], label="estimate")
        if gt_p is not None:
            axes[i].plot(t, gt_p[:, i], label="ground truth")
        if len(upd):
            axes[i].vlines(upd, *axes[i].get_ylim(), colors="r", alpha=0.08, linewidth=0.5)
        axes[i].set_ylabel(f"{name} [m]")
    axes[0].legend(), axes[-1].set_xlabel("t [s]")
    axes[0].set_title("per-axis position; red: accepted visual updates (IMU prediction at 200 Hz not marked)")
    files.append(out / "axes_updates.png")
    fig.tight_layout(), fig.savefig(files[-1], dpi=110), plt.close(fig)

    if gt_p is not None:
        e = p - gt_p
        fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
        for i, name in enumerate("xyz"):
            axes[i].plot(t, e[:, i])
            axes[i].fill_between(t, -2 * res.sigma_p[:, i], 2 * res.sigma_p[:, i], alpha=0.2, label="2 sigma")
            axes[i].set_ylabel(f"error {name} [m]")
        axes[3].plot(t, np.linalg.norm(e, axis=1))
        axes[3].set_ylabel("position error [m]"), axes[3].set_xlabel("t [s]"), axes[0].legend()
        files.append(out / "errors.png")
        fig.tight_layout(), fig.savefig(files[-1], dpi=110), plt.close(fig)
    return files
