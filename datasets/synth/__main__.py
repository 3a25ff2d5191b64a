"""`python -m datasets.synth <kind> ...`: run one synthetic data generator (one sub-command per kind).

    python -m datasets.synth segments --out DIR --n-objects N --views V --seed S [--shard i/n]
    python -m datasets.synth merge-segments DIR [DIR ...] --out DIR

Add a kind by adding a sub-parser in `build_parser` whose ``run`` callback takes the parsed args.
"""

from __future__ import annotations

import argparse
import sys
import time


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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    try:
        message = args.run(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{message} ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
