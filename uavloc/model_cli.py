"""``uavloc info <model.onnx>``: print what an exported model is and expects."""

from __future__ import annotations

import argparse
import json

from uavloc.model import read_metadata


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("info", help="show the metadata of an exported model")
    parser.add_argument("model", help="an .onnx file written by `python -m export`")
    parser.add_argument("--json", action="store_true", help="print the metadata as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    meta = read_metadata(args.model)
    if args.json:
        print(json.dumps({k: v for k, v in meta.to_props().items()}, indent=2))
        return 0
    print(f"{args.model}: family {meta.family}, model {meta.model_name or '-'}, uavloc {meta.uavloc_version}")
    print(f"  exported {meta.exported_at} from commit {meta.git_commit or 'unknown'}")
    for kind, specs in (("input", meta.inputs), ("output", meta.outputs)):
        for t in specs:
            rng = f" range {list(t.value_range)}" if t.value_range else ""
            print(f"  {kind} {t.name}: {t.dtype} {t.shape}{rng} {t.description}".rstrip())
    if meta.class_names:
        print(f"  classes: {', '.join(meta.class_names)}")
    if meta.preprocessing:
        print(f"  preprocessing: {json.dumps(meta.preprocessing, sort_keys=True)}")
    if meta.parity:
        print(f"  parity vs PyTorch: max_abs {meta.parity.get('max_abs')}")
    return 0
