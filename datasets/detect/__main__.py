"""``python -m datasets.detect halmstad --out DIR [--modality IR|V] [--frame-step N]``: convert the real clips.

Writes YOLO (images/<clip>/, labels/<clip>/, data.yaml with clip-level train/val/test lists) and COCO
(annotations_<split>.json); see ``datasets/detect/halmstad.py``.
"""

from __future__ import annotations

import argparse
import sys
import time

from uavloc.errors import UavlocError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m datasets.detect", description=__doc__.splitlines()[0])
    kinds = parser.add_subparsers(dest="kind", required=True, metavar="kind")
    h = kinds.add_parser("halmstad", help="Halmstad drone-detection clips -> YOLO + COCO, split by clip")
    h.add_argument(
        "--source", default="../shared/data/halmstad", help="the Halmstad folder (videos/, labels/)"
    )
    h.add_argument("--out", required=True, help="output folder")
    h.add_argument("--modality", default="IR", choices=["IR", "V"], help="IR (thermal) or V (visible)")
    h.add_argument("--frame-step", type=int, default=5, help="keep every N-th frame (default 5)")
    h.add_argument("--max-frames-per-clip", type=int, default=None)
    h.add_argument("--split-seed", type=int, default=0)
    args = parser.parse_args(argv)
    from datasets.detect.halmstad import HalmstadJob, convert_halmstad

    start = time.perf_counter()
    try:
        root = convert_halmstad(
            HalmstadJob(
                args.source,
                args.out,
                args.modality,
                args.frame_step,
                args.max_frames_per_clip,
                split_seed=args.split_seed,
            )
        )
    except UavlocError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"halmstad {args.modality}: -> {root} ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
