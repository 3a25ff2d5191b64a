"""Frames per second of a synthetic geo-localization data-set run, one process per core.

    python benchmarks/world_generation.py [--processes 2] [--frames 60] [--conditions sunny,fog,night]

Runs ``python -m datasets.synth world --shard i/n`` in ``--processes`` parallel processes (one
(region, flight, altitude) group each) after a first call that builds the region's map, so the
timed part is what a long generation run spends per frame: render RGB + depth + target ids, apply
every condition, encode and write atomically. Reports frames/s of rendered views and of written
images (views x conditions).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402


def world(out: Path, args, extra: list[str]) -> list[str]:
    return [
        sys.executable,
        "-m",
        "datasets.synth",
        "world",
        "--out",
        str(out),
        "--regions",
        args.region,
        "--conditions",
        args.conditions,
        "--frames",
        str(args.frames),
        "--width",
        str(args.width),
        "--height",
        str(args.height),
        "--map-size",
        str(args.map_size),
        "--seed",
        "0",
        *extra,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--conditions", default="sunny,fog,night")
    parser.add_argument("--region", default="swiss_midland")
    parser.add_argument("--map-size", type=float, default=1024.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args()
    altitudes = ",".join(str(200 + 100 * i) for i in range(args.processes))  # one group per process
    out = Path(tempfile.mkdtemp(prefix="uavloc_world_bench_"))
    try:
        start = time.perf_counter()
        subprocess.run(
            world(out, args, ["--altitudes", altitudes, "--shard", f"0/{args.processes}", "--frames", "1"]),
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        map_time = time.perf_counter() - start
        shutil.rmtree(out / "sequences", ignore_errors=True)
        start = time.perf_counter()
        procs = [
            subprocess.Popen(
                world(out, args, ["--altitudes", altitudes, "--shard", f"{i}/{args.processes}"]),
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
            for i in range(args.processes)
        ]
        for p in procs:
            _, err = p.communicate()
            if p.returncode:
                raise SystemExit(f"generation failed: {err.decode()[-2000:]}")
        elapsed = time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)
    n_cond = len(args.conditions.split(","))
    views = args.frames * args.processes
    print_table(
        f"World generation, {args.processes} processes ({machine()})",
        ["region", "image", "conditions", "views", "map build s (+1 frame)", "wall s", "views/s", "images/s"],
        [
            [
                args.region,
                f"{args.width}x{args.height}",
                args.conditions,
                views,
                map_time,
                elapsed,
                views / elapsed,
                views * n_cond / elapsed,
            ]
        ],
    )


if __name__ == "__main__":
    main()
