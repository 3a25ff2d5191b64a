"""Per-epoch training and validation curves of finished (or running) runs, read from their TensorBoard events.

Answers "is it still learning, or fitting the training set?" without opening TensorBoard: train
scalars are averaged over each epoch's logged steps, val scalars are the epoch's value. Works for
any family's run folder (``logs/train/<run>``).

    .venv/bin/python benchmarks/training_curves.py logs/train/bench36ap40cosnogeo_landnet_synth \
        --tags train/loss_x val/loss_x val/rmse_dx_m --every 4
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks._common import format_table  # noqa: E402


def epoch_curves(run: Path, tags: list[str]) -> dict[str, dict[int, float]]:
    """``tag -> {epoch: value}``; train tags averaged over the epoch's steps, others as logged."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted((run / "tensorboard").glob("events.out.tfevents.*"))
    if not files:
        raise SystemExit(f"{run}: no tensorboard/events.out.tfevents.* (is it a logs/train/<run> folder?)")
    step_epoch: dict[int, int] = {}
    series: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for file in files:
        events = EventAccumulator(str(file), size_guidance={"scalars": 0})
        events.Reload()
        available = set(events.Tags()["scalars"])
        if "epoch" in available:
            step_epoch.update({e.step: int(round(e.value)) for e in events.Scalars("epoch")})
        for tag in tags:
            if tag in available:
                series[tag] += [(e.step, e.value) for e in events.Scalars(tag)]
    curves: dict[str, dict[int, float]] = {}
    for tag in tags:
        grouped: dict[int, list[float]] = defaultdict(list)
        for step, value in series.get(tag, []):
            if step in step_epoch:
                grouped[step_epoch[step]].append(value)
        curves[tag] = {epoch: float(np.mean(values)) for epoch, values in grouped.items()}
    return curves


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (logs/train/<run>)")
    ap.add_argument("--tags", nargs="+", default=["train/loss_x", "val/loss_x", "val/rmse_dx_m"])
    ap.add_argument("--every", type=int, default=1, help="print every N-th epoch (and the last)")
    args = ap.parse_args()
    for run in args.runs:
        curves = epoch_curves(run, args.tags)
        epochs = sorted(set().union(*[c.keys() for c in curves.values()]))
        if not epochs:
            raise SystemExit(f"{run}: none of {args.tags} was logged with an epoch")
        shown = [e for e in epochs if e % max(args.every, 1) == 0 or e == epochs[-1]]
        rows = [[e] + [curves[t].get(e, float("nan")) for t in args.tags] for e in shown]
        print(f"\n{run.name}\n")
        print(format_table(["epoch", *args.tags], rows))


if __name__ == "__main__":
    main()
