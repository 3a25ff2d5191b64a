"""LandNet vs PoseNet vs the Table 6 ablations on the same held-out synthetic approaches (Tables 3, 4, 6).

Trains each method with `python -m train` (the real entry point) on `configs/data/landing_synth.yaml`
(12 approaches x 100 frames, split by approach with split_seed 0: 8 train, 1 val, 3 test), at a
CPU-sized image and network, the same epochs/batch/lr for all, then prints the overall RMSE table
(Table 3 layout) and the per-height-band table (Table 4 layout) of the test approaches:

    nice -n 10 .venv/bin/python benchmarks/landnet_compare.py --epochs 4 --parallel 2

Methods: LandNet (FIB + ACFB), LandNet w/o FIB, LandNet w/o ACFB (experiments landnet_synth*),
PoseNet (ResNet-18, experiment posenet_synth); and our variant LandNet with a gated FIB
(landnet_synth_fib_gate, not in the default list). Each run is a subprocess with OMP_NUM_THREADS=1;
``--parallel 2`` runs two at once (one per core). Results: logs/train/bench_<experiment>/ (metrics,
landnet_results.md, trajectory plots) and the combined tables in logs/benchmarks/landnet_compare.md.
``--collect-only --include RUN=LABEL`` adds finished runs of other tags or sizes to the tables; every
row says its parameter count (from its best checkpoint).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import machine  # noqa: E402
from uavloc.io_atomic import write_text_atomic  # noqa: E402
from uavloc.landing.metrics import table3_markdown, table4_markdown  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
METHODS = {
    "landnet_synth": "LandNet",
    "landnet_synth_no_fib": "LandNet w/o FIB",
    "landnet_synth_no_acfb": "LandNet w/o ACFB",
    "landnet_synth_fib_gate": "LandNet, gated FIB",
    "posenet_synth": "PoseNet (ResNet-18)",
}
PAPER_METHODS = [m for m in METHODS if m != "landnet_synth_fib_gate"]  # the default run: Tables 3/6


def parameters_m(run: Path) -> float:
    """Millions of parameters of the network in ``run``'s best checkpoint (NaN when there is none)."""
    from train.checkpoint import load_task  # torch and hydra only when tabulating

    best = run / "checkpoints" / "best.ckpt"
    if not best.is_file():
        return float("nan")
    task, _ = load_task(best, "landnet")
    return sum(p.numel() for p in task.plain_net.parameters()) / 1e6


def geometric_jitter(run: Path) -> str:
    """The run's geometric augmentation, from its saved config (runs before ``geometry`` were "image")."""
    import yaml

    cfg = run / ".hydra" / "config.yaml"
    if not cfg.is_file():
        return "geometric jitter unknown"
    aug = (yaml.safe_load(cfg.read_text()).get("data") or {}).get("augment") or {}
    if aug.get("enabled", True) is False:
        return "no augmentation"
    geometry, roll = aug.get("geometry", "image"), float(aug.get("rotation_deg", 0.0))
    if geometry == "camera":
        pan_tilt = float(aug.get("pan_tilt_deg", 0.0))
        if roll == 0 and pan_tilt == 0:
            return "no geometric jitter"
        return f"camera jitter (label turned): roll {roll:g}, pan/tilt {pan_tilt:g} deg"
    crop = [float(v) for v in aug.get("crop_scale", [1.0, 1.0])]
    if roll == 0 and crop == [1.0, 1.0]:
        return "no geometric jitter"
    return f"image jitter (label unchanged): rotation {roll:g} deg, crop {crop[0]:g}-{crop[1]:g}"


def weight_ema(run: Path) -> str:
    """ ", weight EMA decay d (warm-up ...)" when the run trained with ``callbacks=ema``, else ""."""
    import yaml

    cfg = run / ".hydra" / "config.yaml"
    ema = (
        ((yaml.safe_load(cfg.read_text()) or {}).get("callbacks") or {}).get("ema") if cfg.is_file() else None
    )
    if not ema:
        return ""
    power = ema.get("warmup_power")  # runs before the warm-up existed had none: a constant decay
    return f", weight EMA decay {float(ema['decay']):g} ({'constant' if power is None else f'warm-up power {power:g}'})"


def lightning_duration(minutes: int) -> str:
    """``minutes`` as Lightning's ``max_time`` string DD:HH:MM:SS (it rejects 115 in the minutes field)."""
    days, rest = divmod(minutes, 24 * 60)
    return f"{days:02d}:{rest // 60:02d}:{rest % 60:02d}:00"


def command(experiment: str, args: argparse.Namespace) -> list[str]:
    h, w = args.image_size
    common = [
        f"experiment={experiment}", f"run_name=bench{args.tag}_{experiment}",
        "ckpt_path=last" if args.resume else "overwrite=true",
        f"data.image_size=[{h},{w}]", f"data.batch_size={args.batch_size}", "data.num_workers=1",
        f"trainer.max_epochs={args.epochs}", f"++trainer.max_time={lightning_duration(args.max_minutes)}",
        "trainer.log_every_n_steps=10", "callbacks.progress_bar=null", "++trainer.enable_progress_bar=false", f"model.optimizer.lr={args.lr}",
    ]  # fmt: skip
    if experiment.startswith("posenet"):
        net = [f"model.net.backbone={args.posenet_backbone}", f"model.net.head_hidden={args.head_hidden}"]
    else:
        net = [
            f"model.net.stem_channels={args.stem}", f"model.net.cnn_width={args.cnn_width}",
            f"model.net.stage_blocks=[{','.join(map(str, args.stage_blocks))}]",
            f"model.net.embed_dim={args.embed_dim}", f"model.net.num_heads={args.heads}",
            f"model.net.head_hidden={args.head_hidden}",
        ]  # fmt: skip
    return [sys.executable, "-m", "train", *common, *net, *args.extra]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=",".join(PAPER_METHODS), help="experiments to run (comma-separated)")
    ap.add_argument("--image-size", type=int, nargs=2, default=(64, 96), metavar=("H", "W"))
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--max-minutes", type=int, default=12, help="wall-clock cap per run (Lightning max_time)")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--stem", type=int, default=32)
    ap.add_argument("--cnn-width", type=int, default=32)
    ap.add_argument("--stage-blocks", type=int, nargs=4, default=(2, 2, 2, 1))
    ap.add_argument("--embed-dim", type=int, default=192)
    ap.add_argument("--heads", type=int, default=3)
    ap.add_argument("--head-hidden", type=int, default=256)
    ap.add_argument("--posenet-backbone", default="resnet18")
    ap.add_argument("--parallel", type=int, default=1, help="runs at once (each single-threaded)")
    ap.add_argument("--collect-only", action="store_true", help="only tabulate finished runs")
    ap.add_argument(
        "--resume", action="store_true",
        help="go on with the runs of this --tag from their last.ckpt (same arguments as the interrupted call); "
        "max_time counts the earlier part too, the printed wall only this call's",
    )  # fmt: skip
    ap.add_argument("--tag", default="", help="run names are bench<tag>_<experiment>")
    ap.add_argument(
        "--include", nargs="*", default=[], metavar="RUN=LABEL",
        help="more finished runs (logs/train/RUN, e.g. another --tag's) to tabulate as LABEL",
    )  # fmt: skip
    ap.add_argument("extra", nargs="*", help="more key=value overrides for every run")
    args = ap.parse_args()
    experiments = [e for e in args.methods.split(",") if e]
    included: list[tuple[str, str]] = []  # (run name, label); checked before any training starts
    for item in args.include:
        run_name, sep, label = item.partition("=")
        if not sep or not run_name or not label:
            raise SystemExit(
                f"--include {item!r}: write RUN=LABEL, e.g. bench36ap20cos384_landnet_synth='LandNet 384/6'"
            )
        included.append((run_name, label))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    walls: dict[str, float] = {}
    if not args.collect_only:
        # The first run generates the data (if missing) before any other starts.
        pending = list(experiments)
        running: list[tuple[str, subprocess.Popen, float, object]] = []
        logs = ROOT / "logs" / "benchmarks"
        logs.mkdir(parents=True, exist_ok=True)
        roots = [e.split("=", 1)[1] for e in args.extra if e.startswith("data.root=")]
        root = Path(roots[-1]) if roots else ROOT / "data" / "synth" / "landing_seed0"
        first = not root.is_dir()  # let one run generate the data
        while pending or running:
            while pending and len(running) < (1 if first else max(args.parallel, 1)):
                e = pending.pop(0)
                fh = open(logs / f"landnet_compare{args.tag}_{e}.log", "a" if args.resume else "w")
                running.append(
                    (
                        e,
                        subprocess.Popen(
                            command(e, args), cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT
                        ),
                        time.time(),
                        fh,
                    )
                )
                print(f"started {e}", flush=True)
            time.sleep(5)
            for item in list(running):
                e, proc, t0, fh = item
                if proc.poll() is not None:
                    fh.close()
                    walls[e] = time.time() - t0
                    running.remove(item)
                    first = False
                    print(f"{e}: exit {proc.returncode} after {walls[e] / 60:.1f} min", flush=True)
    overall, bands, info = {}, {}, []
    # (key into walls, run name, label, where its training log is)
    runs = [(e, f"bench{args.tag}_{e}", METHODS.get(e, e), f"logs/benchmarks/landnet_compare{args.tag}_{e}.log")
            for e in experiments]  # fmt: skip
    runs += [(run_name, run_name, label, f"logs/train/{run_name}") for run_name, label in included]
    for e, run_name, name, log in runs:
        run = ROOT / "logs" / "train" / run_name
        path = run / "landnet_results.json"
        if not path.is_file():
            print(f"{name}: no results ({path} missing; see {log})")
            continue
        res = json.loads(path.read_text())
        overall[name], bands[name] = res["bands"]["all"], res["bands"]
        m = (
            json.loads((run / "metrics.json").read_text())["metrics"]
            if (run / "metrics.json").is_file()
            else {}
        )
        info.append(
            f"- {name}: {parameters_m(run):.1f} M parameters, last-epoch val rmse_position_m "
            f"{m.get('val/rmse_position_m', float('nan')):.1f}, {geometric_jitter(run)}{weight_ema(run)}"
            + (
                f", wall {walls[e] / 60:.1f} min{' (resumed part)' if args.resume else ''}"
                if e in walls
                else ""
            )
        )
    h, w = args.image_size
    own_settings = (
        " These settings are the --methods runs'; the --include rows ("
        + ", ".join(run_name for run_name, _ in included)
        + ") keep their own (their runs' .hydra/config.yaml)."
        if included
        else ""
    )
    text = (
        f"# LandNet comparison on held-out synthetic approaches\n\nMachine: {machine()} (shared; runs single-threaded, "
        f"nice 10). Input {h}x{w}, batch {args.batch_size}, {args.epochs} epochs, AdamW lr {args.lr}; LandNet stem "
        f"{args.stem}, CNN width {args.cnn_width}, blocks {list(args.stage_blocks)}, embed {args.embed_dim}/{args.heads} heads; "
        f"PoseNet {args.posenet_backbone}.{own_settings}\n\n## Overall (Table 3 layout)\n\n{table3_markdown(overall)}\n"
        f"## By flight height (Table 4 layout)\n\n{table4_markdown(bands)}\n" + "\n".join(info) + "\n"
    )
    print(text)
    write_text_atomic(ROOT / "logs" / "benchmarks" / f"landnet_compare{args.tag}.md", text)


if __name__ == "__main__":
    main()
