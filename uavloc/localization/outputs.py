"""What a localised flight writes: trajectory (input pose format), per-frame CSV, targets, summary, plot."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from uavloc.io_atomic import write_json_atomic, write_text_atomic
from uavloc.localization.evaluate import per_target_report
from uavloc.metrics.pose import pose_errors
from uavloc.sequence.poses import pose_line

FRAME_COLUMNS = ["name", "timestamp", "accepted", "reason", "cost", "valid_fraction", "wide_search",
                 "render_ms", "extract_ref_ms", "extract_query_ms", "lm_ms", "targets_ms", "wait_ms", "latency_ms"]  # fmt: skip
TIMING_COLUMNS = FRAME_COLUMNS[7:]
# What the acceptance test could use besides the cost: the cost at the prediction before any step,
# and how many kept hypotheses agree with the answer (see FrameEstimate).
SOLVE_COLUMNS = ["prior_cost", "agreement"]


def trajectory_lines(result) -> str:
    """``name lon lat alt roll pitch yaw`` lines, the format the sequence's poses came in."""
    return "".join(pose_line(r.name, result.origin, r.T_cw) + "\n" for r in result.rows)


def frames_csv(result) -> str:
    buf = io.StringIO()
    columns = FRAME_COLUMNS + SOLVE_COLUMNS
    errors = solved = None
    if result.truth_T_cw is not None and result.rows:
        truth = result.truth_T_cw[: len(result.rows)]
        errors = pose_errors(np.stack([r.T_cw for r in result.rows]), truth)
        # the optimiser's answer even where it was rejected (the row's pose is then the prediction):
        # what `uavloc calibrate-cost` judges a threshold by
        solved_T = np.stack(
            [r.T_solved if r.T_solved is not None else np.full((4, 4), np.nan) for r in result.rows]
        )
        solved = pose_errors(solved_T, truth)
        columns += ["error_translation_m", "error_rotation_deg", "error_yaw_deg",
                    "solve_error_translation_m", "solve_error_rotation_deg"]  # fmt: skip
    writer = csv.writer(buf)
    writer.writerow(columns)
    for i, r in enumerate(result.rows):
        t = r.timings_ms
        row = [r.name, f"{r.timestamp:.6f}", int(r.accepted), r.reason, f"{r.cost:.6g}", f"{r.valid_fraction:.4f}",
               int(r.wide_search)] + [f"{t[k]:.3f}" if k in t else "" for k in TIMING_COLUMNS]  # fmt: skip
        row += [f"{r.prior_cost:.6g}", int(r.agreement)]
        if errors is not None:
            row += [
                f"{errors['translation_m'][i]:.4f}",
                f"{errors['rotation_deg'][i]:.4f}",
                f"{errors['yaw_deg'][i]:.4f}",
                _number(solved["translation_m"][i]),
                _number(solved["rotation_deg"][i]),
            ]
        writer.writerow(row)
    return buf.getvalue()


def _number(x: float) -> str:
    return f"{x:.4f}" if math.isfinite(x) else ""


def targets_csv(result) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["name", "target_id", "u", "v", "lat_deg", "lon_deg", "alt_m", "east_m", "north_m", "up_m",
                     "lifted", "reason", "error_m"])  # fmt: skip
    for r in result.rows:
        if r.targets_enu is None:
            continue
        truth = result.targets.truth_enu.get(r.name)
        ok = np.all(np.isfinite(r.targets_enu), axis=1)
        lat, lon, h = (np.full(len(ok), np.nan) for _ in range(3))
        if ok.any():
            lat[ok], lon[ok], h[ok] = result.origin.from_enu_deg(r.targets_enu[ok])
        for k in range(len(ok)):
            e = r.targets_enu[k]
            err = float(np.linalg.norm(e - truth[k])) if truth is not None and ok[k] else math.nan
            writer.writerow([r.name, int(r.target_ids[k]), f"{r.target_uv[k, 0]:.2f}", f"{r.target_uv[k, 1]:.2f}",
                             f"{lat[k]:.9f}", f"{lon[k]:.9f}", f"{h[k]:.3f}", f"{e[0]:.3f}", f"{e[1]:.3f}", f"{e[2]:.3f}",
                             int(ok[k]), r.target_reasons[k], f"{err:.3f}"])  # fmt: skip
    return buf.getvalue()


def write_flight(result, out: Path, plots: bool = True) -> Path:
    """Write every output of a flight under ``out`` (atomically, file by file); returns ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "poses.txt", trajectory_lines(result))
    write_text_atomic(out / "frames.csv", frames_csv(result))
    if any(r.targets_enu is not None for r in result.rows):
        write_text_atomic(out / "targets.csv", targets_csv(result))
    summary = {"sequence": result.sequence, "camera": result.camera.to_dict(), **result.metrics,
               "per_target": per_target_report(result)}  # fmt: skip
    write_json_atomic(out / "summary.json", _jsonable(summary))
    if plots:
        from uavloc.localization.plots import plot_flight

        plot_flight(result, out / "trajectory.png")
    return out


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    return obj
