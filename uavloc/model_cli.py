"""``uavloc info <model.onnx>`` (what an exported model is and expects) and ``uavloc quantize`` (int8 copy)."""

from __future__ import annotations

import argparse
import json

from uavloc.model import read_metadata


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("info", help="show the metadata of an exported model")
    parser.add_argument("model", help="an .onnx file written by `python -m export`")
    parser.add_argument("--json", action="store_true", help="print the metadata as JSON")
    parser.set_defaults(func=run)

    q = sub.add_parser("quantize", help="write an int8 copy of a model for faster CPU inference")
    q.add_argument("--model", required=True, help="float .onnx written by `python -m export`")
    q.add_argument("--out", required=True, help="where to write the int8 .onnx")
    q.add_argument(
        "--calibration", nargs="+",
        help="PiLoT: sequence folders, image folders or images like the ones you will fly",
    )  # fmt: skip
    q.add_argument(
        "--dynamic", action="store_true",
        help="Mask R-CNN-lite: int8 MatMul/Gemm (box head) weights, no calibration",
    )  # fmt: skip
    q.add_argument("--width", type=int, default=256, help="working width to calibrate at (px)")
    q.add_argument("--count", type=int, default=32, help="calibration frames (spread over the sources)")
    q.add_argument("--min-cosine", type=float, default=0.95, help="refuse below this feature agreement")
    q.set_defaults(func=quantize)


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


def quantize(args: argparse.Namespace) -> int:
    from uavloc.errors import InputError
    from uavloc.quantize import calibration_images, quantize_dynamic_model, quantize_model

    if args.dynamic:
        info = quantize_dynamic_model(args.model, args.out)
        print(f"wrote {args.out} ({info['scheme']}: {info['quantized_nodes']} nodes)")
        return 0
    if not args.calibration:
        raise InputError("quantize: pass --calibration <frames> (PiLoT, static int8) or --dynamic")
    images = calibration_images(args.calibration, args.width, count=args.count)
    scores = quantize_model(args.model, args.out, images, min_cosine=args.min_cosine)
    print(
        f"wrote {args.out} (int8, calibrated on {len(images)} frames at {images[0].shape[1]}x{images[0].shape[0]})"
    )
    for name, value in scores.items():
        kind = "cosine to float" if name.startswith("features") else "mean |diff| to float"
        print(f"  {name}: {kind} {value:.4f}")
    return 0
