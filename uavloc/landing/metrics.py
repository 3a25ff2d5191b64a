"""LandNet's evaluation (papers/004 Tables 3-4): RMSE of dX, dY, dZ (m) and of roll, pitch, yaw (deg),
overall and per altitude band (515-400, 400-300, 300-200, below 200 ft).

Errors are those of the aircraft (body origin at the IMU) in the runway frame, recovered from the
camera pose through the mount as the runtime does; the Euler angles are ZYX w.r.t. the NED aligned
with the runway frame (the same frame for truth and estimate, so the difference is exact).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from uavloc.landing.pose import aircraft_T_rb, attitude_in_frame

# (name, upper ft, lower ft]; the first band includes frames just above 515 ft.
BANDS: tuple[tuple[str, float, float], ...] = (
    ("515-400", np.inf, 400.0),
    ("400-300", 400.0, 300.0),
    ("300-200", 300.0, 200.0),
    ("below 200", 200.0, -np.inf),
)
COLUMNS = ("dx_m", "dy_m", "dz_m", "droll_deg", "dpitch_deg", "dyaw_deg")
HEADERS = ("ΔX (m)", "ΔY (m)", "ΔZ (m)", "Δξ roll (deg)", "Δφ pitch (deg)", "Δθ yaw (deg)")


def wrap_deg(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def aircraft_errors(T_rc_est: np.ndarray, T_rc_gt: np.ndarray, T_bc: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame signed errors (estimate - truth) of the aircraft position (m) and Euler angles (deg)."""
    return body_errors(aircraft_T_rb(T_rc_est, T_bc), aircraft_T_rb(T_rc_gt, T_bc))


def body_errors(A: np.ndarray, B: np.ndarray) -> dict[str, np.ndarray]:
    """Signed errors of body poses ``A`` (estimate) vs ``B`` (truth), both ``[N,4,4]`` body -> runway."""
    d = A[:, :3, 3] - B[:, :3, 3]
    ypr = wrap_deg(np.degrees(attitude_in_frame(A[:, :3, :3]) - attitude_in_frame(B[:, :3, :3])))
    return {
        "dx_m": d[:, 0], "dy_m": d[:, 1], "dz_m": d[:, 2],
        "droll_deg": ypr[:, 2], "dpitch_deg": ypr[:, 1], "dyaw_deg": ypr[:, 0],
    }  # fmt: skip


def rmse(errors: Mapping[str, np.ndarray], mask: np.ndarray | None = None) -> dict[str, float]:
    out = {}
    for k in COLUMNS:
        e = np.asarray(errors[k], np.float64)
        e = e if mask is None else e[mask]
        out[k] = float(np.sqrt(np.mean(e**2))) if e.size else float("nan")
    out["position_m"] = float(np.sqrt(out["dx_m"] ** 2 + out["dy_m"] ** 2 + out["dz_m"] ** 2))
    out["frames"] = float(np.asarray(errors["dx_m"]).size if mask is None else int(np.sum(mask)))
    return out


def band_masks(
    height_ft: np.ndarray, bands: Sequence[tuple[str, float, float]] = BANDS
) -> dict[str, np.ndarray]:
    h = np.asarray(height_ft, np.float64)
    return {name: (h <= hi) & (h > lo) if np.isfinite(hi) else (h > lo) for name, hi, lo in bands}


def band_rmse(errors: Mapping[str, np.ndarray], height_ft: np.ndarray) -> dict[str, dict[str, float]]:
    """``{"all": rmse, "515-400": rmse, ...}`` (bands without frames are left out)."""
    out = {"all": rmse(errors)}
    for name, mask in band_masks(height_ft).items():
        if mask.any():
            out[name] = rmse(errors, mask)
    return out


def table3_markdown(results: Mapping[str, Mapping[str, float]]) -> str:
    """Table 3 layout: one row per method (overall RMSE)."""
    lines = ["| Method | " + " | ".join(HEADERS) + " |", "|---|" + "---|" * len(HEADERS)]
    for method, r in results.items():
        lines.append(f"| {method} | " + " | ".join(_cell(r.get(k), k) for k in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def table4_markdown(results: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """Table 4 layout: rows = (flight height band, method), columns = the six RMSEs."""
    lines = [
        "| Flight height (ft) | Method | " + " | ".join(HEADERS) + " |",
        "|---|---|" + "---|" * len(HEADERS),
    ]
    for band, _, _ in BANDS:
        for method, per_band in results.items():
            r = per_band.get(band)
            if r is not None:
                lines.append(
                    f"| {band} | {method} | " + " | ".join(_cell(r.get(k), k) for k in COLUMNS) + " |"
                )
    return "\n".join(lines) + "\n"


def _cell(v: float | None, key: str) -> str:
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v:.2f}" if key.endswith("_m") else f"{v:.3f}"
