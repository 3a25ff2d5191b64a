"""The acceptance threshold of a PiLoT model, calibrated on held-out flights: ``uavloc calibrate-cost``.

Why: the tracker accepts a frame when its final feature-metric cost is at most ``max_cost``, and
that cost's scale belongs to the model (its features, its confidence heads, its input
normalisation), not to the tracker. A fixed default that suits one model accepts another's failed
cold starts (measured: a per-image-normalised model accepted 10 m / 11 deg starts at cost 0.29 under
the default 0.42 and then drifted hundreds of metres). The threshold is chosen from what
``uavloc evaluate`` wrote for flights with ground truth, so the model's own cost-error relation
decides it, and it travels in the model file's metadata (``preprocessing.max_cost``), which
:meth:`LocalizerConfig.from_model` reads.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavloc.errors import DataError, InputError, ModelFileError
from uavloc.io_atomic import write_bytes_atomic
from uavloc.model import read_metadata, update_preprocessing

CALIBRATABLE_FAMILIES = ("pilot",)


@dataclass
class CostSamples:
    """Final cost of every solved frame and whether its pose was right (within the tolerances)."""

    cost: np.ndarray  # float64 [N]
    good: np.ndarray  # bool [N]
    sequences: int
    # int [N]: kept hypotheses agreeing with the answer (None: the runs did not record it)
    agreement: np.ndarray | None = None


def read_flight_costs(runs: Iterable[str | Path], good_m: float = 5.0, good_deg: float = 5.0) -> CostSamples:
    """Costs and correctness of the frames under ``uavloc evaluate`` output folders (``*/frames.csv``).

    Frames without a finite cost (nothing solved) carry no information about the threshold and are
    skipped; a folder without ground-truth errors is refused, since correctness cannot be judged.
    """
    runs = [Path(r) for r in runs]
    costs, good, agreement, n_seq = [], [], [], 0
    for run in runs:
        files = sorted(run.glob("*/frames.csv")) + (
            [run / "frames.csv"] if (run / "frames.csv").is_file() else []
        )
        if not files:
            raise DataError(f"{run}: no frames.csv below it; pass folders written by `uavloc evaluate`")
        for f in files:
            with open(f, newline="") as fh:
                rows = list(csv.DictReader(fh))
            if rows and "error_translation_m" not in rows[0]:
                raise DataError(
                    f"{f}: no error columns (the flight had no ground truth); calibrate on flights with poses"
                )
            n_seq += 1
            # The optimiser's own answer where the run recorded it: a rejected frame's row pose is the
            # motion prediction, which says nothing about whether its cost belonged to a right solve.
            prefix = "solve_error_" if rows and "solve_error_translation_m" in rows[0] else "error_"
            for r in rows:
                c = float(r["cost"]) if r["cost"] not in ("", None) else math.inf
                if not math.isfinite(c) or r[prefix + "translation_m"] in ("", None):
                    continue
                costs.append(c)
                agreement.append(int(r["agreement"]) if r.get("agreement") not in ("", None) else -1)
                good.append(
                    float(r[prefix + "translation_m"]) <= good_m
                    and float(r[prefix + "rotation_deg"]) <= good_deg
                )
    if not costs:
        raise DataError(f"no solved frames under {[str(r) for r in runs]}; nothing to calibrate on")
    agree = np.asarray(agreement, np.int64)
    return CostSamples(
        np.asarray(costs, np.float64), np.asarray(good, bool), n_seq, agree if np.all(agree >= 0) else None
    )


@dataclass
class Acceptance:
    """A calibrated acceptance test: ``cost <= max_cost``, or ``cost <= agreed_max_cost`` with at least
    ``min_agreement`` agreeing hypotheses (``agreed_max_cost <= max_cost``: the cost alone; ``max_cost``
    0: agreement is required)."""

    max_cost: float
    agreed_max_cost: float
    min_agreement: int
    right_accepted: int  # right frames of the calibration flights it accepts
    accepted: int


def calibrate_acceptance(
    samples: CostSamples, precision: float = 0.95, agreements: Iterable[int] = (2, 3, 4)
) -> Acceptance:
    """The acceptance test that accepts the most right frames while ``precision`` of all it accepts
    are right: ``cost <= max_cost``, or ``cost <= agreed_max_cost`` with ``min_agreement`` agreeing
    hypotheses; searched exhaustively over ``min_agreement`` in ``agreements`` and both thresholds
    (``max_cost`` 0 makes agreement mandatory; no candidate better than the cost alone: the cost alone).

    The frames accepted on the cost alone without the agreement must meet ``precision`` by
    themselves too, not only inside the pooled total. Why: on held-out night and fog flights an
    answer that only its own hypothesis reached was right 5 % of the time (244 frames), the start of
    a drift, while answers several hypotheses reached were right at costs a single threshold must
    reject; pooled, a few cheap lone answers would ride on the many agreed ones.
    """
    cost, good = _check(samples.cost, samples.good)
    t_alone = acceptance_threshold(cost, good, precision)
    alone = cost <= t_alone
    best = Acceptance(t_alone, 0.0, 2, int((alone & good).sum()), int(alone.sum()))
    if samples.agreement is None:
        return best
    for n in sorted({int(a) for a in agreements if int(a) >= 2}):
        agreed = samples.agreement >= n
        # t1 (cost alone) runs over 0 and the distinct costs up to the cost-only threshold; for each,
        # the frames the agreement rule adds come in cost order, and the cut keeps the precision.
        for t1 in np.r_[0.0, np.unique(cost[alone])]:
            base = cost <= t1
            extra = ~base & agreed
            lone = base & ~agreed  # accepted on the cost alone: held to the precision by themselves
            if not extra.any() or (lone.any() and good[lone].mean() < precision):
                continue
            order = np.argsort(cost[extra], kind="stable")
            c, g = cost[extra][order], good[extra][order]
            last_of_value = np.r_[c[1:] != c[:-1], True]
            right = int((base & good).sum()) + np.cumsum(g)
            ok = np.flatnonzero(
                last_of_value & (right / (int(base.sum()) + np.arange(1, len(g) + 1)) >= precision)
            )
            if len(ok) and right[ok[-1]] > best.right_accepted:
                best = Acceptance(
                    float(t1), float(c[ok[-1]]), n, int(right[ok[-1]]), int(base.sum()) + int(ok[-1]) + 1
                )
    return best


def acceptance_threshold(cost: np.ndarray, good: np.ndarray, precision: float = 0.95) -> float:
    """The largest cost ``t`` such that, among frames of cost <= t, at least ``precision`` are right.

    Returns the cost of the last frame of the longest such prefix (sorted by cost); 0.0 when even the
    lowest-cost frame is wrong (accepting nothing is then the only threshold that meets the target).
    """
    if not 0.0 < precision <= 1.0:
        raise InputError(f"precision must be in (0, 1], got {precision}")
    cost, good = _check(cost, good)
    order = np.argsort(cost, kind="stable")
    c, g = cost[order], good[order]
    # Cut only between distinct costs: frames with equal cost are accepted or rejected together.
    last_of_value = np.r_[c[1:] != c[:-1], True]
    prefix_precision = np.cumsum(g) / np.arange(1, len(g) + 1)
    ok = np.flatnonzero(last_of_value & (prefix_precision >= precision))
    return float(c[ok[-1]]) if len(ok) else 0.0


def false_accept_threshold(cost: np.ndarray, good: np.ndarray, rate: float = 0.05) -> float:
    """The largest cost ``t`` that lets at most ``rate`` of the wrong frames through (cost <= t).

    Puts the tracker's asymmetric risk first (a wrong frame accepted feeds the motion model, a right
    one rejected costs one prediction), but on SynthCity-6-like flights it rejected every night frame
    and scored below the precision rule (docs/localization.md). 0.0 when no threshold
    lets through few enough (only possible for rate < 1 / wrong frames with ties at the lowest cost).
    """
    if not 0.0 <= rate < 1.0:
        raise InputError(f"rate must be in [0, 1), got {rate}")
    cost, good = _check(cost, good)
    wrong = np.sort(cost[~good])
    if not len(wrong):
        return float(cost.max())  # nothing wrong to keep out
    # Accept all right frames below the first wrong cost that must stay rejected.
    allowed = int(np.floor(rate * len(wrong) + 1e-9))
    if allowed >= len(wrong):
        return float(cost.max())
    first_rejected = wrong[allowed]
    below = cost[cost < first_rejected]
    return float(below.max()) if len(below) else 0.0


def _check(cost: np.ndarray, good: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cost, good = np.asarray(cost, np.float64), np.asarray(good, bool)
    if cost.shape != good.shape or cost.ndim != 1 or not len(cost):
        raise InputError(f"cost and good must be equal-length 1-D arrays, got {cost.shape} and {good.shape}")
    return cost, good


def threshold_table(samples: CostSamples, thresholds: Iterable[float]) -> str:
    """Markdown: per threshold on the cost alone, the share of right frames kept and of wrong frames
    let through."""
    lines = ["| max_cost | right frames accepted | wrong frames accepted | precision |", "|---|---|---|---|"]
    c, g = samples.cost, samples.good
    for t in thresholds:
        acc = c <= t
        kept = acc[g].mean() if g.any() else float("nan")
        through = acc[~g].mean() if (~g).any() else float("nan")
        prec = g[acc].mean() if acc.any() else float("nan")
        lines.append(f"| {t:.3f} | {kept:.3f} | {through:.3f} | {prec:.3f} |")
    return "\n".join(lines)


def agreement_table(samples: CostSamples) -> str:
    """Markdown: per agreement count, the frames and the share of them that are right."""
    lines = ["| agreeing hypotheses | frames | right |", "|---|---|---|"]
    for a in np.unique(samples.agreement):
        m = samples.agreement == a
        lines.append(f"| {int(a)} | {int(m.sum())} | {samples.good[m].mean():.3f} |")
    return "\n".join(lines)


def write_max_cost(
    model: str | Path,
    out: str | Path,
    max_cost: float,
    info: dict,
    agreed_max_cost: float = 0.0,
    min_agreement: int = 2,
) -> Path:
    """Copy ``model`` to ``out`` (may be the same path) with ``preprocessing.max_cost`` (and the
    agreement rule, see :class:`Acceptance`) set; atomic."""
    import onnx

    model, out = Path(model), Path(out)
    meta = read_metadata(model)
    if meta.family not in CALIBRATABLE_FAMILIES:
        raise ModelFileError(
            f"{model}: a '{meta.family}' model; the cost threshold belongs to {list(CALIBRATABLE_FAMILIES)} models"
        )
    if not (math.isfinite(max_cost) and max_cost >= 0):
        raise InputError(f"max_cost must be finite and >= 0, got {max_cost}")
    proto = onnx.load(str(model))
    if int(min_agreement) < 1 or not (math.isfinite(agreed_max_cost) and agreed_max_cost >= 0):
        raise InputError(
            f"min_agreement must be >= 1 and agreed_max_cost finite and >= 0, got {min_agreement}, {agreed_max_cost}"
        )
    values = {"max_cost": float(max_cost), "agreed_max_cost": float(agreed_max_cost),
              "min_agreement": int(min_agreement), "cost_calibration": info}  # fmt: skip
    update_preprocessing(proto, values, str(model))
    write_bytes_atomic(out, proto.SerializeToString())
    return out
