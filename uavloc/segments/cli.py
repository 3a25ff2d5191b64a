"""``uavloc describe`` and ``uavloc match``: SegMap descriptors and KD-tree retrieval from the command line."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uavloc.io_atomic import atomic_write
from uavloc.segments.descriptor import DescriptorIndex, SegmentDescriber
from uavloc.segments.segmappy_io import read_segment_set


def add_parser(sub: argparse._SubParsersAction) -> None:
    describe = sub.add_parser("describe", help="descriptors of a segmappy segment folder with a segmap model")
    describe.add_argument("--model", required=True, help="segmap .onnx from `python -m export`")
    describe.add_argument("--segments", required=True, help="folder in the segmappy layout")
    describe.add_argument(
        "--out", required=True, help="output .npz (segment_ids, duplicate_ids, descriptors)"
    )
    describe.add_argument("--batch-size", type=int, default=256)
    describe.set_defaults(func=run_describe)

    match = sub.add_parser("match", help="k nearest map segments of every query segment (KD-tree)")
    match.add_argument("--model", required=True, help="segmap .onnx from `python -m export`")
    match.add_argument("--map", required=True, help="segmappy folder of the map segments")
    match.add_argument("--query", required=True, help="segmappy folder of the query segments")
    match.add_argument("--k", type=int, default=5, help="neighbours per query (default 5, as the thesis)")
    match.add_argument(
        "--out", help="CSV of matches: query_segment_id query_duplicate_id rank map_segment_id distance"
    )
    match.add_argument("--batch-size", type=int, default=256)
    match.set_defaults(func=run_match)


def run_describe(args: argparse.Namespace) -> int:
    segments = read_segment_set(args.segments)
    describer = SegmentDescriber(args.model, batch_size=args.batch_size)
    start = time.perf_counter()
    descriptors = describer.describe(segments)
    elapsed = time.perf_counter() - start
    out = Path(args.out)
    with atomic_write(out, "wb") as handle:
        np.savez(
            handle,
            segment_ids=segments.segment_ids,
            duplicate_ids=segments.duplicate_ids,
            descriptors=descriptors,
        )
    print(
        f"{len(descriptors)} descriptors of dim {descriptors.shape[1]} -> {out} ({len(descriptors) / elapsed:.0f} segments/s)"
    )
    return 0


def run_match(args: argparse.Namespace) -> int:
    describer = SegmentDescriber(args.model, batch_size=args.batch_size)
    map_set, query_set = read_segment_set(args.map), read_segment_set(args.query)
    index = DescriptorIndex(describer.describe(map_set), ids=map_set.segment_ids)
    distances, _, ids = index.query(describer.describe(query_set), k=args.k)
    if args.out:
        k = ids.shape[1]
        rows = np.column_stack(
            [
                np.repeat(query_set.segment_ids, k),
                np.repeat(query_set.duplicate_ids, k),
                np.tile(np.arange(1, k + 1), len(ids)),
                ids.reshape(-1),
            ]
        )
        with atomic_write(args.out, "w") as handle:
            handle.write("query_segment_id query_duplicate_id rank map_segment_id distance\n")
            np.savetxt(
                handle, np.column_stack([rows, distances.reshape(-1)]), fmt=["%d", "%d", "%d", "%d", "%.6f"]
            )
    shared = np.isin(query_set.segment_ids, map_set.segment_ids)
    hits = (ids == query_set.segment_ids[:, None])[shared]
    print(f"{len(ids)} queries against {len(index)} map segments, k={ids.shape[1]}")
    if shared.any():
        print(
            f"  queries whose id is in the map: {shared.sum()}; top-1 {hits[:, 0].mean():.3f}, top-{ids.shape[1]} {hits.any(1).mean():.3f}"
        )
    return 0
