"""Tables of localised flights (markdown) and the folder-wide evaluation behind ``uavloc evaluate``."""

from __future__ import annotations

import logging
from collections.abc import Sequence as Seq
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.io_atomic import write_json_atomic, write_text_atomic
from uavloc.localization.evaluate import target_errors
from uavloc.localization.outputs import _jsonable
from uavloc.metrics.pose import pose_errors, pose_recalls
from uavloc.sequence import Sequence, find_sequences

log = logging.getLogger(__name__)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "-" if not np.isfinite(v) else f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def flight_table(results: Seq[Any]) -> str:
    """One row per flight: errors, recalls, losses, completeness, targets, speed."""
    head = ("| sequence | frames | median t (m) | RMSE t (m) | median R (deg) | R@1m1deg | R@3m3deg | R@5m5deg "
            "| losses | completeness | target median (m) | target R@3m | fps |")  # fmt: skip
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        m = r.metrics
        tg = m.get("targets", {})
        cells = [r.sequence, m["frames"], m.get("median_translation_m", float("nan")), m.get("rmse_translation_m", float("nan")),
                 m.get("median_rotation_deg", float("nan")), m.get("recall_1m_1deg", float("nan")),
                 m.get("recall_3m_3deg", float("nan")), m.get("recall_5m_5deg", float("nan")), m["tracking_losses"],
                 m["completeness"], tg.get("median_error_m", float("nan")), tg.get("recall_3m", float("nan")), m["fps"]]  # fmt: skip
        lines.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
    return "\n".join(lines)


def pooled_metrics(results: Seq[Any]) -> dict[str, Any]:
    """Errors and recalls over every frame of ``results`` together (not an average of sequences)."""
    T_est = [
        np.stack([r.T_cw for r in res.rows]) for res in results if res.truth_T_cw is not None and res.rows
    ]
    T_gt = [res.truth_T_cw[: len(res.rows)] for res in results if res.truth_T_cw is not None and res.rows]
    out: dict[str, Any] = {"sequences": len(results), "frames": int(sum(len(r.rows) for r in results))}
    if T_est:
        e = pose_errors(np.concatenate(T_est), np.concatenate(T_gt))
        t, rot = e["translation_m"], e["rotation_deg"]
        out.update(median_translation_m=float(np.median(t)), rmse_translation_m=float(np.sqrt(np.mean(t * t))),
                   median_rotation_deg=float(np.median(rot)), **pose_recalls(t, rot))  # fmt: skip
    out["tracking_losses"] = int(sum(r.tracking_losses for r in results))
    out["completeness"] = float(np.mean(np.concatenate([[row.accepted for row in r.rows] for r in results])))
    te = np.concatenate([target_errors(r) for r in results]) if results else np.zeros(0)
    if len(te):
        finite = te[np.isfinite(te)]
        out["target_median_error_m"] = float(np.median(finite)) if len(finite) else float("nan")
        for m in (1, 3, 5):
            out[f"target_recall_{m}m"] = float(np.mean(np.nan_to_num(te, nan=np.inf) <= m))
    return out


def evaluate_folder(
    model: str | Path,
    root: Path,
    out: Path,
    match: str | None = None,
    threads: int | None = None,
    **settings: Any,
) -> str:
    """Localise every sequence under ``root``; write per-sequence outputs, ``summary.json`` and ``results.md``."""
    from uavloc.errors import DataError, MissingFileError
    from uavloc.localization.extractor import FeatureExtractor
    from uavloc.localization.pipeline import localize_sequence

    if not Path(root).is_dir():
        raise MissingFileError(f"--root {root}: no such folder; pass a folder of sequences")
    folders = [f for f in find_sequences(root) if match is None or match in f.name]
    if not folders:
        raise DataError(
            f"{root}: no sequences found (folders with a uavloc manifest.json)"
            + (f" whose name contains {match!r}" if match is not None else "")
        )
    extractor = FeatureExtractor(model, intra_op_threads=threads)
    results, groups = [], {}
    for folder in folders:
        res = localize_sequence(extractor, folder, out=out / folder.name, **settings)
        results.append(res)
        seq = Sequence.open(folder, check_files=False)
        for key in (f"condition={seq.condition}", f"altitude={seq.manifest.get('altitude_m', '?'):g}m"):
            groups.setdefault(key, []).append(res)
        log.info("%s: %s", folder.name, res.metrics.get("recall_5m_5deg"))
    summary = {"overall": pooled_metrics(results), "groups": {k: pooled_metrics(v) for k, v in sorted(groups.items())},
               "sequences": {r.sequence: r.metrics for r in results}}  # fmt: skip
    write_json_atomic(out / "summary.json", _jsonable(summary))
    head = "| group | frames | median t (m) | median R (deg) | R@1m1deg | R@3m3deg | R@5m5deg | losses | completeness | target median (m) |"
    rows = [head, "|" + "---|" * (head.count("|") - 1)]
    for name, m in [("all", summary["overall"]), *summary["groups"].items()]:
        cells = [name, m["frames"], m.get("median_translation_m", float("nan")), m.get("median_rotation_deg", float("nan")),
                 m.get("recall_1m_1deg", float("nan")), m.get("recall_3m_3deg", float("nan")),
                 m.get("recall_5m_5deg", float("nan")), m["tracking_losses"], m["completeness"],
                 m.get("target_median_error_m", float("nan"))]  # fmt: skip
        rows.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
    table = "\n".join(rows) + "\n\n" + flight_table(results) + "\n"
    write_text_atomic(out / "results.md", table)
    return table
