"""Trained LandNet / PoseNet runs re-tested on a larger held-out set of approaches (Tables 3-4 + per approach).

Three test approaches leave each comparison at the mercy of which three they are. This script takes
finished runs (``logs/train/<run>``, e.g. from ``landnet_compare.py``), tests each one's best (or ``--checkpoint last``)
checkpoint with ``python -m train.eval`` (the real entry point) on every approach under ``--root``,
and prints the overall and per-band tables plus each approach's ΔX and, for every pair of runs, on how many
approaches each one is lower. Render the held-out approaches once, in the training approaches'
world (copy its ``maps`` folder so the map is the same) with seeds the training set did not use:

    mkdir -p data/synth/landing_heldout12_seed1000 && cp -r data/synth/landing36_seed0/maps data/synth/landing_heldout12_seed1000/
    .venv/bin/python -c "from datasets.landing.dataset import synthesize_approaches; \\
        synthesize_approaches('data/synth/landing_heldout12_seed1000', approaches=12, seed=1000)"
    .venv/bin/python benchmarks/landnet_heldout.py --root data/synth/landing_heldout12_seed1000 --tag 12 \\
        bench36ap20cosnogeo_posenet_synth=PoseNet bench36ap20cosnogeo_landnet_synth=LandNet

``--mean 'LandNet=LandNet s0,LandNet s1'`` adds a row of the mean RMSEs of those runs (one model's seeds).
Output: logs/eval/heldout<tag>_<run>/ (metrics, landnet_results.json) and logs/benchmarks/landnet_heldout<tag>.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import format_table, machine  # noqa: E402
from benchmarks.landnet_compare import geometric_jitter, weight_ema  # noqa: E402
from uavloc.io_atomic import write_text_atomic  # noqa: E402
from uavloc.landing.metrics import COLUMNS, table3_markdown, table4_markdown  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def run_settings(run: Path) -> tuple[str, list[int]]:
    """The experiment name and input size (height, width) ``run`` was trained with (its saved Hydra config)."""
    import yaml

    hydra_cfg, cfg = run / ".hydra" / "hydra.yaml", run / ".hydra" / "config.yaml"
    if not hydra_cfg.is_file() or not cfg.is_file():
        raise SystemExit(
            f"{run}: no .hydra/hydra.yaml + config.yaml; pass a logs/train/<run> folder of `python -m train`"
        )
    experiment = yaml.safe_load(hydra_cfg.read_text())["hydra"]["runtime"]["choices"]["experiment"]
    size = yaml.safe_load(cfg.read_text())["data"]["image_size"]
    return str(experiment), [int(v) for v in size]


def eval_command(
    run: Path, eval_name: str, root: Path, approaches: list[str], checkpoint: str = "best"
) -> list[str]:
    experiment, (h, w) = run_settings(run)
    ckpt = run / "checkpoints" / f"{checkpoint}.ckpt"
    if not ckpt.is_file():
        raise SystemExit(f"{ckpt}: missing; the run has not finished (or kept no {checkpoint} checkpoint)")
    return [
        sys.executable, "-m", "train.eval", f"experiment={experiment}", f"ckpt_path={ckpt}", f"run_name={eval_name}",
        f"data.root={root}", "data.synthesize_if_missing=false", f"data.test_approaches=[{','.join(approaches)}]",
        f"data.image_size=[{h},{w}]", "data.num_workers=1", "callbacks.progress_bar=null",
        "++trainer.enable_progress_bar=false", "+task_overrides.trajectory_plots=false",
    ]  # fmt: skip


def win_counts(
    per_approach: dict[str, dict[str, dict[str, float]]], labels: list[str], approaches: list[str], key: str
) -> list[list[object]]:
    """Rows of a label x label table: on how many common approaches the row has a lower ``key`` than the column."""
    rows: list[list[object]] = []
    for m in labels:
        row: list[object] = [m]
        for other in labels:
            common = [a for a in approaches if a in per_approach[m] and a in per_approach[other]]
            better = sum(per_approach[m][a][key] < per_approach[other][a][key] for a in common)
            row.append("-" if m == other else f"{better}/{len(common)}")
        rows.append(row)
    return rows


def group_means(
    results: dict[str, dict[str, float]], groups: dict[str, list[str]]
) -> dict[str, dict[str, float]]:
    """Per group, the plain mean of each RMSE over its member labels (e.g. one model's seeds).

    Labels without results are left out of their group's mean, and the row is named with how many went in.
    """
    out: dict[str, dict[str, float]] = {}
    for name, members in groups.items():
        present = [results[m] for m in members if m in results]
        if not present:
            continue
        keys = [k for k in COLUMNS if all(k in r for r in present)]
        out[f"{name}, mean of {len(present)}"] = {k: sum(r[k] for r in present) / len(present) for k in keys}
    return out


def parse_groups(items: list[str], labels: list[str]) -> dict[str, list[str]]:
    """``NAME=LABEL,LABEL,...`` items as a dict; every label must be one of the runs' labels.

    Labels may hold commas themselves ("LandNet, 80 ep, seed 0"): the pieces between commas are joined
    back into the longest run label they spell, from left to right.
    """
    groups: dict[str, list[str]] = {}
    for item in items:
        name, sep, members = item.partition("=")
        pieces = members.split(",")
        if not sep or not name.strip() or not members.strip():
            raise SystemExit(f"--mean {item!r}: write NAME=LABEL,LABEL, e.g. 'LandNet=LandNet s0,LandNet s1'")
        names, i = [], 0
        while i < len(pieces):
            for j in range(len(pieces), i, -1):
                candidate = ",".join(pieces[i:j]).strip()
                if candidate in labels:
                    names.append(candidate)
                    i = j
                    break
            else:
                raise SystemExit(
                    f"--mean {item!r}: {pieces[i].strip()!r} is not a run label (labels: {labels})"
                )
        groups[name.strip()] = names
    return groups


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "runs", nargs="+", metavar="RUN=LABEL", help="finished runs under logs/train and their row labels"
    )
    ap.add_argument("--root", type=Path, required=True, help="folder of held-out approach_* folders")
    ap.add_argument("--tag", default="", help="eval runs are logs/eval/heldout<tag>_<run>")
    ap.add_argument("--parallel", type=int, default=2, help="evaluations at once (each single-threaded)")
    ap.add_argument("--collect-only", action="store_true", help="only tabulate finished evaluations")
    ap.add_argument(
        "--checkpoint",
        choices=("best", "last"),
        default="best",
        help="which checkpoint of each run to test (best: lowest validation metric; last: end of the schedule)",
    )
    ap.add_argument(
        "--mean",
        action="append",
        default=[],
        metavar="NAME=LABEL,LABEL",
        help="add a row with the mean RMSEs of these runs (e.g. one model's seeds); repeatable",
    )
    args = ap.parse_args()
    root = args.root.resolve()
    approaches = sorted(p.name for p in root.glob("approach_*") if p.is_dir())
    if not approaches:
        raise SystemExit(f"--root {root}: no approach_* folders; render some (see this script's docstring)")
    runs: list[tuple[Path, str, str]] = []
    for item in args.runs:
        name, sep, label = item.partition("=")
        if not sep or not label:
            raise SystemExit(f"{item!r}: write RUN=LABEL, e.g. bench36ap20cosnogeo_landnet_synth=LandNet")
        run = ROOT / "logs" / "train" / name
        if not run.is_dir():
            raise SystemExit(f"{run}: no such run folder")
        runs.append((run, f"heldout{args.tag}_{name}", label))
    groups = parse_groups(args.mean, [label for _, _, label in runs])
    if not args.collect_only:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        logs = ROOT / "logs" / "benchmarks"
        logs.mkdir(parents=True, exist_ok=True)
        pending = list(runs)
        while pending:
            batch, pending = pending[: max(args.parallel, 1)], pending[max(args.parallel, 1) :]
            procs = []
            for run, eval_name, _ in batch:
                fh = open(logs / f"{eval_name}.log", "w")
                cmd = eval_command(run, eval_name, root, approaches, args.checkpoint)
                procs.append(
                    (
                        eval_name,
                        subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT),
                        fh,
                    )
                )
            for eval_name, proc, fh in procs:
                proc.wait()
                fh.close()
                print(f"{eval_name}: exit {proc.returncode}", flush=True)
    overall, bands, per_approach, info = {}, {}, {}, []
    for run, eval_name, label in runs:
        path = ROOT / "logs" / "eval" / eval_name / "landnet_results.json"
        if not path.is_file():
            print(f"{label}: no results ({path} missing; see logs/benchmarks/{eval_name}.log)")
            continue
        res = json.loads(path.read_text())
        overall[label], bands[label], per_approach[label] = (
            res["bands"]["all"],
            res["bands"],
            res["approaches"],
        )
        info.append(f"- {label}: `{run.name}`, {geometric_jitter(run)}{weight_ema(run)}")
    labels = list(per_approach)
    for band in {b for per_band in bands.values() for b in per_band}:  # "all" among them: the overall rows
        with_band = {m: per_band[band] for m, per_band in bands.items() if band in per_band}
        for mean_name, r in group_means(with_band, groups).items():
            bands.setdefault(mean_name, {})[band] = r
    overall.update(
        {m: per_band["all"] for m, per_band in bands.items() if m not in overall and "all" in per_band}
    )
    rows = [[a] + [per_approach[m].get(a, {}).get("dx_m", float("nan")) for m in labels] for a in approaches]
    wins = []
    if len(labels) > 1:
        for key in ("dx_m", "dy_m", "dz_m", "dyaw_deg"):
            wins.append(
                f"Approaches (of those both ran) where the row's {key} RMSE is lower than the column's:\n"
            )
            wins.append(
                format_table(["row beats column", *labels], win_counts(per_approach, labels, approaches, key))
            )
            wins.append("")
    text = (
        f"# LandNet / PoseNet runs on {len(approaches)} held-out approaches\n\nMachine: {machine()}. Held-out "
        f"approaches: {root} ({', '.join(approaches)}); each run's {args.checkpoint} checkpoint, tested with train.eval.\n\n"
        f"## Overall (Table 3 layout)\n\n{table3_markdown(overall)}\n"
        f"## By flight height (Table 4 layout)\n\n{table4_markdown(bands)}\n"
        f"## ΔX RMSE (m) per approach\n\n{format_table(['approach', *labels], rows)}\n\n"
        + "\n".join(wins + [""] + info)
        + "\n"
    )
    print(text)
    write_text_atomic(ROOT / "logs" / "benchmarks" / f"landnet_heldout{args.tag}.md", text)


if __name__ == "__main__":
    main()
