"""Flight-level metrics of a tracked sequence: pose errors and recalls, losses, completeness, targets."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavloc.metrics.pose import pose_errors, pose_recalls

TARGET_THRESHOLDS_M = (1.0, 3.0, 5.0)


def target_errors(result) -> np.ndarray:
    """3D error (m) of every lifted target observation with a known true position (NaN = not lifted)."""
    errors = []
    for row in result.rows:
        if row.targets_enu is None:
            continue
        truth = result.targets.truth_enu.get(row.name)
        if truth is None:
            continue
        e = np.linalg.norm(row.targets_enu - truth, axis=1)
        errors.append(
            np.where(np.all(np.isfinite(truth), axis=1), e, np.nan)[np.all(np.isfinite(truth), axis=1)]
        )
    return np.concatenate(errors) if errors else np.zeros(0)


def flight_metrics(result) -> dict[str, Any]:
    """Per-sequence summary as the PiLoT issue reports it (errors need ground truth)."""
    rows = result.rows
    n = len(rows)
    accepted = np.array([r.accepted for r in rows], dtype=bool)
    timings = {}
    for key in (
        "render_ms",
        "extract_ref_ms",
        "extract_query_ms",
        "lm_ms",
        "targets_ms",
        "wait_ms",
        "latency_ms",
    ):
        per_render = key in ("render_ms", "extract_ref_ms")  # over rendered references, not reused ones
        values = [
            r.timings_ms[key]
            for r in rows
            if key in r.timings_ms and not (per_render and r.timings_ms.get("reference_reused"))
        ]
        if values:
            timings[key] = float(np.median(values))
    out: dict[str, Any] = {
        "frames": n,
        "accepted": int(accepted.sum()),
        "completeness": float(accepted.mean()) if n else 0.0,
        "tracking_losses": int(result.tracking_losses),
        "fps": float(n / result.wall_s) if result.wall_s > 0 else float("nan"),
        "steady_fps": _steady_fps(rows),
        "median_timings_ms": timings,
        "references_rendered": float(np.mean([not r.timings_ms.get("reference_reused", 0.0) for r in rows]))
        if n
        else 0.0,
    }
    if result.truth_T_cw is not None and n:
        T_est = np.stack([r.T_cw for r in rows])
        err = pose_errors(T_est, result.truth_T_cw[:n])
        t, r = err["translation_m"], err["rotation_deg"]
        out.update(
            median_translation_m=float(np.median(t)),
            rmse_translation_m=float(np.sqrt(np.mean(t * t))),
            median_rotation_deg=float(np.median(r)),
            rmse_rotation_deg=float(np.sqrt(np.mean(r * r))),
            median_yaw_deg=float(np.median(err["yaw_deg"])),
            **pose_recalls(t, r),
        )
    te = target_errors(result)
    n_obs = sum(len(result.targets.uv.get(r.name, ())) for r in rows)
    if n_obs:
        finite = te[np.isfinite(te)]
        out["targets"] = {
            "observations": int(n_obs),
            "lifted": int(len(finite)),
            "median_error_m": float(np.median(finite)) if len(finite) else float("nan"),
            **{f"recall_{m:g}m": float(np.mean(np.nan_to_num(te, nan=np.inf) <= m)) if len(te) else 0.0
               for m in TARGET_THRESHOLDS_M},
        }  # fmt: skip
    return out


def per_target_report(result) -> list[dict[str, Any]]:
    """One entry per target id: observations, lifted count, median error, last position (ENU)."""
    by_id: dict[int, dict[str, Any]] = {}
    for row in result.rows:
        if row.targets_enu is None:
            continue
        truth = result.targets.truth_enu.get(row.name)
        for k, tid in enumerate(row.target_ids):
            entry = by_id.setdefault(
                int(tid), {"target_id": int(tid), "observations": 0, "lifted": 0, "errors": []}
            )
            entry["observations"] += 1
            if np.all(np.isfinite(row.targets_enu[k])):
                entry["lifted"] += 1
                entry["last_enu"] = row.targets_enu[k].tolist()
                if truth is not None and np.all(np.isfinite(truth[k])):
                    entry["errors"].append(float(np.linalg.norm(row.targets_enu[k] - truth[k])))
    report = []
    for entry in sorted(by_id.values(), key=lambda e: e["target_id"]):
        errs = entry.pop("errors")
        entry["median_error_m"] = float(np.median(errs)) if errs else float("nan")
        report.append(entry)
    return report


def _steady_fps(rows: list) -> float:
    """Frames per second from the first pose out to the last: the rate once running (start-up excluded)."""
    t = np.array([getattr(r, "published_s", np.nan) for r in rows], dtype=np.float64)
    if len(t) < 3 or not np.all(np.isfinite(t)) or t[-1] <= t[0]:
        return float("nan")
    return float((len(t) - 1) / (t[-1] - t[0]))
