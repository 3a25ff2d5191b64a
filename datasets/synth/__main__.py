"""`python -m datasets.synth <kind> ...`: run one synthetic data generator (one sub-command per kind).

    python -m datasets.synth segments --out DIR --n-objects N --views V --seed S [--shard i/n]
    python -m datasets.synth merge-segments DIR [DIR ...] --out DIR
    python -m datasets.synth world --out DIR --regions R,.. --conditions C,.. --altitudes A,.. --frames N
                                   --seed S [--shard i/n] [--preset synthcity6-test]
    python -m datasets.synth approach --out DIR --region airfield_temperate --frames N [--ir] [--fog]
    python -m datasets.synth preview --sequence DIR [DIR ...] --out sheet.png
    python -m datasets.synth indoor --out DIR --rooms N --mapping-seconds S --testing-seconds S [--shard i/n]
    python -m datasets.synth aerial-targets --out DIR --sequences N --frames F [--terrain-frames T] [--shard i/n]

Add a kind by adding a sub-parser in `build_parser` whose ``run`` callback takes the parsed args.
"""

from __future__ import annotations

import argparse
import sys
import time

from uavloc.errors import UavlocError


def _run_segments(args: argparse.Namespace) -> str:
    from datasets.segmap.synth import SynthConfig, parse_shard, write_synth_segments

    shard = parse_shard(args.shard)
    config = SynthConfig(n_objects=args.n_objects, views=args.views, seed=args.seed)
    folder = write_synth_segments(args.out, config, shard)
    return f"segments: objects {shard[0]}::{shard[1]} of {args.n_objects} x {args.views} views -> {folder}"


def _run_merge_segments(args: argparse.Namespace) -> str:
    from datasets.segmap.synth import merge_segment_shards

    folder = merge_segment_shards(args.dirs, args.out)
    return f"merge-segments: {len(args.dirs)} shards -> {folder}"


def _run_world(args: argparse.Namespace) -> str:
    from datasets.segmap.synth import parse_shard
    from datasets.synth.generate import groups, job_from_args, run_world

    shard = parse_shard(args.shard)
    job = job_from_args(args)
    summary = run_world(job, shard)
    n_groups = len(groups(job))
    return (
        f"world: groups {shard[0]}::{shard[1]} of {n_groups} ({summary['groups']} here), "
        f"{summary['frames_rendered']} frames rendered -> {args.out}"
    )


def _run_approach(args: argparse.Namespace) -> str:
    from datasets.synth.approach import ApproachJob, run_approach

    job = ApproachJob(
        args.out, region=args.region, frames=args.frames, seed=args.seed, ir=args.ir, fog=args.fog,
        image_format=args.image_format,
    )  # fmt: skip
    folder = run_approach(job)
    return f"approach: {args.frames} frames -> {folder}"


def _run_preview(args: argparse.Namespace) -> str:
    from datasets.synth.preview import write_preview

    path = write_preview(args.sequence, args.out, columns=args.columns, thumb=args.thumb)
    return f"preview: {len(args.sequence)} sequence(s) -> {path} ({path.stat().st_size / 1e6:.2f} MB)"


def _run_aerial_targets(args: argparse.Namespace) -> str:
    from datasets.segmap.synth import parse_shard
    from datasets.synth.aerial_targets import AerialTargetsConfig, write_aerial_targets

    config = AerialTargetsConfig(
        sequences=args.sequences, frames_per_sequence=args.frames, width=args.width, height=args.height,
        terrain_frames=args.terrain_frames, ir_fraction=args.ir_fraction, seed=args.seed,
    )  # fmt: skip
    folder = write_aerial_targets(args.out, config, parse_shard(args.shard))
    return f"aerial-targets: {args.sequences} sequences x {args.frames} frames -> {folder}"


def _run_indoor(args: argparse.Namespace) -> str:
    from datasets.segmap.synth import parse_shard
    from datasets.synth.indoor import IndoorConfig, merge_indoor, write_indoor_dataset

    if args.merge:
        return f"indoor: merged -> {merge_indoor(args.out)}"
    f = args.width * 386.0 / 640
    config = IndoorConfig(rooms=args.rooms, seed=args.seed, width=args.width, height=args.height, fx=f, fy=f,
                          mapping_seconds=args.mapping_seconds, testing_seconds=args.testing_seconds)  # fmt: skip
    shard = parse_shard(args.shard)
    folder = write_indoor_dataset(args.out, config, shard)
    return f"indoor: rooms {shard[0]}::{shard[1]} of {args.rooms} -> {folder}"


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be >= 1")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m datasets.synth", description=__doc__.splitlines()[0])
    kinds = parser.add_subparsers(dest="kind", required=True, metavar="kind")

    seg = kinds.add_parser("segments", help="SegMap segments in the segmappy layout")
    seg.add_argument("--out", required=True, help="output folder (shards go to OUT/shard_i_of_n)")
    seg.add_argument("--n-objects", type=_positive, default=400, help="distinct objects (default 400)")
    seg.add_argument("--views", type=_positive, default=6, help="observations per object (default 6)")
    seg.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    seg.add_argument("--shard", default=None, help="'i/n': write objects i, i+n, ... only")
    seg.set_defaults(run=_run_segments)

    merge = kinds.add_parser("merge-segments", help="merge finished segment shards by their manifests")
    merge.add_argument("dirs", nargs="+", help="shard folders")
    merge.add_argument("--out", required=True, help="merged output folder")
    merge.set_defaults(run=_run_merge_segments)

    world = kinds.add_parser(
        "world", help="procedural maps + geo-localization sequences (PiLoT/UAVD4L format)"
    )
    world.add_argument("--out", required=True, help="output folder (maps/ and sequences/ go inside)")
    world.add_argument(
        "--regions", default="swiss_midland", help="region names, 'train', 'synthcity6-test' or 'all'"
    )
    world.add_argument("--conditions", default="sunny", help="sunny,cloudy,sunset,night,fog,rain,snow,clean")
    world.add_argument("--altitudes", default="200", help="flight heights above ground, m (100..800)")
    world.add_argument("--flights", default="barrel_roll", help="barrel_roll,cruise,sweep")
    world.add_argument(
        "--frames", type=_positive, default=900, help="frames per sequence at 30 fps (default 900)"
    )
    world.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    world.add_argument("--shard", default=None, help="'i/n': render groups i, i+n, ... only")
    world.add_argument(
        "--preset", default=None, help="synthcity6-test: 6 unseen regions x 5 conditions x 200/500 m"
    )
    world.add_argument("--width", type=_positive, default=640, help="image width (px)")
    world.add_argument("--height", type=_positive, default=480, help="image height (px)")
    world.add_argument("--hfov-deg", type=float, default=60.0, help="horizontal field of view (deg)")
    world.add_argument(
        "--map-size", type=float, default=None, help="region size in m (default: the region's)"
    )
    world.add_argument(
        "--origin", default=None, help="'lat_deg,lon_deg,h0' WGS84 anchor of every map (default: per region)"
    )
    world.add_argument("--dsm-res", type=float, default=2.0, help="DSM cell size in m (default 2)")
    world.add_argument(
        "--ortho-res", type=float, default=0.5, help="orthophoto pixel size in m (default 0.5)"
    )
    world.add_argument(
        "--workers", type=_positive, default=1, help="processes building orthophoto bands (default 1)"
    )
    world.add_argument("--depth", default="png16", choices=("png16", "npy", "none"), help="depth storage")
    world.add_argument("--image-format", default="png", choices=("png", "jpg"))
    world.add_argument("--vehicles", type=int, default=6, help="moving vehicles per flight (0: no targets)")
    world.add_argument("--people", type=int, default=6, help="walking people per flight")
    world.set_defaults(run=_run_world)

    app = kinds.add_parser("approach", help="forward-looking runway approaches (LandNet landing format)")
    app.add_argument("--out", required=True, help="output sequence folder")
    app.add_argument("--region", default="airfield_temperate", help="an airfield region")
    app.add_argument("--frames", type=_positive, default=1400, help="frames from 515 ft to touchdown")
    app.add_argument("--seed", type=int, default=0)
    app.add_argument("--ir", action="store_true", help="IR-like grey images (FLIR-style)")
    app.add_argument("--fog", action="store_true", help="add fog")
    app.add_argument("--image-format", default="png", choices=("png", "jpg"))
    app.set_defaults(run=_run_approach)

    prev = kinds.add_parser("preview", help="contact sheet of frames per condition + trajectory over the map")
    prev.add_argument(
        "--sequence", nargs="+", required=True, help="sequence folder(s); siblings of the same flight join"
    )
    prev.add_argument("--out", required=True, help="PNG to write")
    prev.add_argument("--columns", type=_positive, default=4, help="frames per condition (default 4)")
    prev.add_argument("--thumb", type=_positive, default=320, help="thumbnail width in px (default 320)")
    prev.set_defaults(run=_run_preview)

    air = kinds.add_parser(
        "aerial-targets", help="small drones/birds/aircraft over sky and terrain (YOLO + COCO)"
    )
    air.add_argument(
        "--out", required=True, help="output folder (images/, labels/, data.yaml, annotations_*.json)"
    )
    air.add_argument("--sequences", type=_positive, default=200, help="sequences (split groups), default 200")
    air.add_argument("--frames", type=_positive, default=5, help="frames per sequence (default 5)")
    air.add_argument("--width", type=_positive, default=320)
    air.add_argument("--height", type=_positive, default=256)
    air.add_argument(
        "--terrain-frames", type=int, default=8, help="world frames rendered as terrain (0: sky only)"
    )
    air.add_argument("--ir-fraction", type=float, default=0.2, help="fraction of thermal-looking sequences")
    air.add_argument("--seed", type=int, default=0)
    air.add_argument("--shard", default=None, help="'i/n': write sequences i, i+n, ... only")
    air.set_defaults(run=_run_aerial_targets)

    ind = kinds.add_parser("indoor", help="RGB-D indoor rooms, 7 classes, COCO RLE (Mask R-CNN-lite)")
    ind.add_argument("--out", required=True, help="output folder (room flights, annotations.json, manifest)")
    ind.add_argument("--rooms", type=_positive, default=12, help="rooms (split groups), default 12")
    ind.add_argument("--mapping-seconds", type=float, default=12.0, help="5 Hz mapping flight per room (s)")
    ind.add_argument("--testing-seconds", type=float, default=0.0, help="30 Hz testing flight per room (s)")
    ind.add_argument("--width", type=_positive, default=640)
    ind.add_argument("--height", type=_positive, default=480)
    ind.add_argument("--seed", type=int, default=0)
    ind.add_argument("--shard", default=None, help="'i/n': rooms i, i+n, ... only (merge with --merge after)")
    ind.add_argument("--merge", action="store_true", help="only merge the finished flights under --out")
    ind.set_defaults(run=_run_indoor)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    try:
        message = args.run(args)
    except (ValueError, FileNotFoundError, UavlocError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{message} ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
