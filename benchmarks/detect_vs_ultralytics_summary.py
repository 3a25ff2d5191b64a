"""Tabulate repeated ``detect_vs_ultralytics.py`` runs: each run, then each group's mean over its seeds.

    python benchmarks/detect_vs_ultralytics_summary.py \
        --group "IR recipe, IR 6 ep=IR_w0125_irrec,IR_w0125_irrec_s1" --group "..."

A group is ``label=tag,tag,...`` where a tag names ``logs/bench/detect_vs_ultralytics_<tag>/results.json``
(the benchmark's ``--modality`` followed by its ``--tag``). The gain is our mean over Ultralytics'
mean, minus 1, so a seed that went badly for either side counts in full. ``--scoring multi-label``
takes both models' multi-label scores (every class over the threshold, as YOLO validators score)
instead of one class per box. Writes the tables to stdout and to ``--out`` (markdown).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import format_table, print_table  # noqa: E402
from uavloc.io_atomic import write_text_atomic  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
COLUMNS = {
    "mAP50": "mAP50",
    "mAP50-95": "mAP50_95",
    "<32 px (COCO small)": "mAP50_95/size_coco_small",
    "8-16 px": "mAP50_95/size_small",
    "16-32 px": "mAP50_95/size_medium",
    ">32 px": "mAP50_95/size_large",
}


SCORING = {"one-class": "metrics", "multi-label": "metrics_multi_label"}


def load_run(tag: str, scoring: str = "one-class") -> dict:
    """The two models' metrics of one benchmark run, with its seed and epochs."""
    path = REPO / "logs" / "bench" / f"detect_vs_ultralytics_{tag}" / "results.json"
    if not path.is_file():
        raise SystemExit(
            f"{path}: no such results; run benchmarks/detect_vs_ultralytics.py with that tag first"
        )
    data = json.loads(path.read_text())
    res = data["results"]
    if "ultralytics_yolov8n" not in res:
        raise SystemExit(
            f"{path}: has no Ultralytics result; run it without --skip-ultralytics or copy one in"
        )
    key = SCORING[scoring]
    if any(key not in res[m] for m in ("ours", "ultralytics_yolov8n")):
        raise SystemExit(
            f"{path}: has no {scoring} scores; re-score it with detect_vs_ultralytics.py (its arguments) "
            "--skip-ours --skip-ultralytics"
        )
    run_args = data.get("first_run_args", data["args"])
    seed = run_args.get("seed")
    return {
        "tag": tag,
        "epochs": run_args["epochs"],
        "seed": "default" if seed is None else seed,
        "ours": res["ours"][key],
        "ultralytics": res["ultralytics_yolov8n"][key],
    }


def _value(metrics: dict, key: str) -> float:
    v = metrics.get(key)
    return float("nan") if v is None else float(v)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--group", action="append", required=True, help="label=tag,tag,... (repeatable)")
    p.add_argument("--scoring", choices=list(SCORING), default="one-class")
    p.add_argument(
        "--out",
        default=None,
        help="markdown file (default logs/benchmarks/detect_vs_ultralytics_summary[_multi-label].md)",
    )
    args = p.parse_args()

    groups = []
    for spec in args.group:
        label, sep, tags = spec.partition("=")
        if not sep or not tags:
            raise SystemExit(f"--group {spec!r}: expected label=tag,tag,...")
        groups.append(
            (label.strip(), [load_run(t.strip(), args.scoring) for t in tags.split(",") if t.strip()])
        )

    header = ["group", "run", "epochs", "seed", "model", *COLUMNS]
    per_run = []
    for label, runs in groups:
        for r in runs:
            for model in ("ours", "ultralytics"):
                per_run.append(
                    [label, r["tag"], r["epochs"], r["seed"], model]
                    + [_value(r[model], k) for k in COLUMNS.values()]
                )
    summary = []
    for label, runs in groups:
        ours = np.array([[_value(r["ours"], k) for k in COLUMNS.values()] for r in runs])
        ultra = np.array([[_value(r["ultralytics"], k) for k in COLUMNS.values()] for r in runs])
        mo, mu = ours.mean(0), ultra.mean(0)
        summary.append([label, len(runs), "ours (mean)", *mo])
        summary.append([label, len(runs), "Ultralytics (mean)", *mu])
        summary.append([label, len(runs), "gain, %", *(100.0 * (mo / mu - 1.0))])
    summary_header = ["group", "runs", "model", *COLUMNS]
    print_table("Each run", header, per_run)
    print_table("Mean over each group's runs", summary_header, summary)
    suffix = "" if args.scoring == "one-class" else f"_{args.scoring}"
    out = Path(args.out or REPO / "logs" / "benchmarks" / f"detect_vs_ultralytics_summary{suffix}.md")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        out,
        f"Scoring: {args.scoring}\n\n## Each run\n\n{format_table(header, per_run)}\n\n"
        f"## Mean over each group's runs\n\n{format_table(summary_header, summary)}\n",
    )
    print(f"-> {out}")


if __name__ == "__main__":
    main()
