"""Standard multi-object metrics through maintained libraries: MOTA/MOTP/IDF1 (py-motmetrics) and HOTA
(TrackEval's reference implementation). Both are imported lazily: they are evaluation-only
dependencies (``pip install motmetrics trackeval``).

TrackEval's PyPI package hard-requires the GUI ``opencv-python`` (which would clash with the
headless OpenCV the runtime uses), so it is not a declared dependency: install it with
``pip install --no-deps trackeval``; without it the HOTA keys are left out and ``hota=True`` raises.

Inputs are MOT-style arrays: ``frame, id, x1, y1, x2, y2`` rows for ground truth and tracker output.
Matching uses IoU >= 0.5 for CLEAR/Identity, HOTA integrates over its alpha thresholds 0.05..0.95.
"""

from __future__ import annotations

import numpy as np

from uavloc.errors import UavlocError
from uavloc.tracking.matching import iou_matrix

__all__ = ["mot_metrics", "mot_metrics_many", "hota_available"]


def _need(name: str):
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError as exc:  # pragma: no cover - exercised only where the package is missing
        hint = (
            "pip install --no-deps trackeval tabulate"
            if name.startswith("trackeval")
            else f"pip install {name}"
        )
        raise UavlocError(f"{name} is needed for MOTA/IDF1/HOTA; install it: {hint}") from exc


def _by_frame(rows: np.ndarray, frames: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 6)
    order = np.argsort(rows[:, 0], kind="stable")
    rows = rows[order]
    cuts = np.searchsorted(rows[:, 0], frames, side="left"), np.searchsorted(rows[:, 0], frames, side="right")
    return [(rows[a:b, 1].astype(np.int64), rows[a:b, 2:6]) for a, b in zip(*cuts)]


def _accumulate(gt: np.ndarray, pred: np.ndarray, iou_threshold: float):
    mm = _need("motmetrics")
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 6)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 6)
    frames = np.unique(np.concatenate([gt[:, 0], pred[:, 0]]))
    g_frames, p_frames = _by_frame(gt, frames), _by_frame(pred, frames)
    acc = mm.MOTAccumulator(auto_id=False)
    gt_ids, tr_ids = np.unique(gt[:, 1]).astype(np.int64), np.unique(pred[:, 1]).astype(np.int64)
    g_map = {v: i for i, v in enumerate(gt_ids)}
    t_map = {v: i for i, v in enumerate(tr_ids)}
    data = {"gt_ids": [], "tracker_ids": [], "similarity_scores": []}
    for f, (gi, gb), (ti, tb) in zip(frames, g_frames, p_frames):
        iou = iou_matrix(gb, tb)
        dist = np.where(iou >= iou_threshold, 1.0 - iou, np.nan)
        acc.update(gi.tolist(), ti.tolist(), dist, frameid=int(f))
        data["gt_ids"].append(np.array([g_map[v] for v in gi], dtype=int))
        data["tracker_ids"].append(np.array([t_map[v] for v in ti], dtype=int))
        data["similarity_scores"].append(iou)
    data.update(
        num_gt_dets=len(gt), num_tracker_dets=len(pred), num_gt_ids=len(gt_ids), num_tracker_ids=len(tr_ids),
        num_timesteps=len(frames),
    )  # fmt: skip
    return acc, data


_CLEAR = ["mota", "motp", "idf1", "num_switches", "recall", "precision"]


def hota_available() -> bool:
    """True when TrackEval can be imported (HOTA is then computed)."""
    import importlib.util

    return importlib.util.find_spec("trackeval") is not None


def mot_metrics(
    gt: np.ndarray, pred: np.ndarray, iou_threshold: float = 0.5, hota: bool | None = None
) -> dict[str, float]:
    """MOTA, MOTP (1 - mean IoU of matches), IDF1, ID switches, recall, precision and HOTA/DetA/AssA
    (means over HOTA's alphas) of one sequence. ``hota=None``: HOTA when TrackEval is installed."""
    return mot_metrics_many([(gt, pred)], iou_threshold, hota)


def mot_metrics_many(
    pairs: list[tuple[np.ndarray, np.ndarray]], iou_threshold: float = 0.5, hota: bool | None = None
) -> dict[str, float]:
    """The same metrics over several sequences, pooled as the libraries pool them (motmetrics'
    overall row, TrackEval's ``combine_sequences``)."""
    mm = _need("motmetrics")
    if hota is None:
        hota = hota_available()
    metric = _need("trackeval.metrics.hota").HOTA() if hota else None
    accs, hotas = [], {}
    for k, (gt, pred) in enumerate(pairs):
        acc, data = _accumulate(gt, pred, iou_threshold)
        accs.append(acc)
        if metric is not None:
            hotas[str(k)] = metric.eval_sequence(data)
    mh = mm.metrics.create()
    names = [str(k) for k in range(len(accs))]
    summary = mh.compute_many(accs, metrics=_CLEAR, names=names, generate_overall=len(accs) > 1)
    row = summary.iloc[-1]
    out = {k: float(row[k]) for k in _CLEAR}
    if metric is None:
        return out
    res = hotas["0"] if len(hotas) == 1 else metric.combine_sequences(hotas)
    out.update(
        HOTA=float(np.mean(res["HOTA"])), DetA=float(np.mean(res["DetA"])), AssA=float(np.mean(res["AssA"]))
    )
    return out
