"""Flight plots as papers/000 Fig. 11: XY track, altitude, pitch and yaw, estimate vs ground truth.

matplotlib is optional in the runtime: without it, ``plot_flight`` returns None and says so.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from uavloc.metrics.pose import camera_centres

log = logging.getLogger(__name__)


def _pitch_yaw_deg(T_cw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Optical-axis pitch below the horizon and heading (deg, from east, counter-clockwise)."""
    axis = T_cw[:, 2, :3]  # camera z in world = third row of R_cw
    pitch = np.degrees(np.arcsin(np.clip(-axis[:, 2], -1, 1)))
    yaw = np.degrees(np.unwrap(np.arctan2(axis[:, 1], axis[:, 0])))
    return pitch, yaw


def plot_flight(result, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.info("matplotlib is not installed: no flight plot (pip install matplotlib)")
        return None
    T_est = np.stack([r.T_cw for r in result.rows])
    t = np.array([r.timestamp for r in result.rows])
    ok = np.array([r.accepted for r in result.rows])
    c_est = camera_centres(T_est)
    p_est, y_est = _pitch_yaw_deg(T_est)
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    truth = result.truth_T_cw[: len(T_est)] if result.truth_T_cw is not None else None
    if truth is not None:
        c_gt = camera_centres(truth)
        p_gt, y_gt = _pitch_yaw_deg(truth)
        ax[0, 0].plot(c_gt[:, 0], c_gt[:, 1], "k-", lw=2, label="ground truth")
        ax[0, 1].plot(t, c_gt[:, 2], "k-", lw=2)
        ax[1, 0].plot(t, p_gt, "k-", lw=2)
        ax[1, 1].plot(t, y_gt, "k-", lw=2)
    ax[0, 0].plot(c_est[:, 0], c_est[:, 1], "C0.-", ms=3, label="PiLoT")
    ax[0, 0].plot(c_est[~ok, 0], c_est[~ok, 1], "rx", label="rejected")
    ax[0, 0].set(xlabel="east (m)", ylabel="north (m)", title="track", aspect="equal")
    ax[0, 0].legend()
    ax[0, 1].plot(t, c_est[:, 2], "C0.-", ms=3)
    ax[0, 1].set(xlabel="time (s)", ylabel="altitude ENU z (m)", title="altitude")
    ax[1, 0].plot(t, p_est, "C0.-", ms=3)
    ax[1, 0].set(xlabel="time (s)", ylabel="deg", title="pitch (optical axis below horizon)")
    ax[1, 1].plot(t, y_est, "C0.-", ms=3)
    ax[1, 1].set(xlabel="time (s)", ylabel="deg", title="yaw (optical axis heading)")
    fig.suptitle(result.sequence)
    fig.tight_layout()
    from uavloc.io_atomic import atomic_write

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)
    return path
