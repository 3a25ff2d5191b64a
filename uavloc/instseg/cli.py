"""``uavloc segment``: Mask R-CNN-lite on RGB-D frames -> COCO-RLE predictions + world segments (segmappy).

    uavloc segment --model maskrcnn.onnx --sequence <seq> --out <dir>            # RGB-D sequence layout
    uavloc segment --model maskrcnn.onnx --rgb c.png --depth d.png --intrinsics K.json \
                   [--depth-scale 5000] [--pose x,y,z,qw,qx,qy,qz] --out <dir>   # one frame

Writes ``<dir>/predictions.json`` (per frame: name, timestamp, detections with box, class, score
and an uncompressed COCO RLE mask, as the thesis stores them), ``<dir>/segments/`` (the segmappy
layout of `uavloc.segments.extraction`) and, with ``--vis``, overlays under ``<dir>/vis/``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uavloc.cli_args import parse_pose7
from uavloc.errors import InputError
from uavloc.io_atomic import write_json_atomic


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("segment", help="instance masks + segments from RGB-D frames with a Mask R-CNN model")
    p.add_argument("--model", required=True, help="maskrcnn .onnx from `python -m export`")
    p.add_argument("--sequence", help="RGB-D sequence folder (rgb/, depth/, intrinsics.json, poses.csv)")
    p.add_argument("--rgb", help="one RGB image (with --depth and --intrinsics)")
    p.add_argument("--depth", help="its registered 16-bit depth PNG")
    p.add_argument("--intrinsics", help="intrinsics JSON (width height fx fy cx cy [depth_scale])")
    p.add_argument("--pose", help="T_wc of the single frame as x,y,z,qw,qx,qy,qz (default: identity)")
    p.add_argument("--depth-scale", type=float, help="depth units per metre (overrides the intrinsics file)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--score-threshold", type=float, default=0.5)
    p.add_argument("--min-points", type=int, default=900, help="drop segments with fewer raw points")
    p.add_argument("--voxel", type=float, default=0.05, help="voxel size in metres (0 = keep every point)")
    p.add_argument("--keep-people", action="store_true", help="keep the dynamic 'People' class")
    p.add_argument("--max-depth", type=float, default=10.0, help="ignore depth beyond this (m)")
    p.add_argument("--every", type=int, default=1, help="use every n-th frame of the sequence")
    p.add_argument("--max-frames", type=int, default=0, help="stop after this many frames (0 = all)")
    p.add_argument("--threads", type=int, default=0, help="onnxruntime intra-op threads (0 = default)")
    p.add_argument("--vis", action="store_true", help="write overlay PNGs")
    p.set_defaults(func=run_segment)


def _frames(args):
    from uavloc.geometry.rotations import quat_to_matrix
    from uavloc.instseg.rgbd_io import read_intrinsics, read_poses

    if args.sequence:
        seq = Path(args.sequence)
        if not seq.is_dir():
            raise InputError(f"--sequence {seq}: no such folder")
        intr = read_intrinsics(Path(args.intrinsics) if args.intrinsics else seq / "intrinsics.json")
        stamps, names, T_wc = read_poses(seq / "poses.csv")
        frames = [
            (n, float(t), seq / "rgb" / f"{n}.png", seq / "depth" / f"{n}.png", T)
            for n, t, T in zip(names, stamps, T_wc)
        ][:: max(args.every, 1)]
    elif args.rgb and args.depth and args.intrinsics:
        T = np.eye(4)
        if args.pose:
            position, quaternion = parse_pose7(args.pose, "--pose")
            T[:3, :3] = quat_to_matrix(quaternion)
            T[:3, 3] = position
        intr = read_intrinsics(args.intrinsics)
        frames = [(Path(args.rgb).stem, 0.0, Path(args.rgb), Path(args.depth), T)]
    else:
        raise InputError("pass --sequence <folder>, or --rgb, --depth and --intrinsics for one frame")
    if args.max_frames > 0:
        frames = frames[: args.max_frames]
    scale = args.depth_scale if args.depth_scale else intr.depth_scale
    return intr, scale, frames


def _overlay(rgb: np.ndarray, det, names) -> np.ndarray:
    import cv2

    from uavloc.segments.extraction import LABEL_PALETTE

    out = rgb.astype(np.float64)
    for m, k in zip(det.masks, det.labels):
        out[m] = 0.5 * out[m] + 0.5 * LABEL_PALETTE[int(k) % len(LABEL_PALETTE)]
    out = out.astype(np.uint8)
    for b, k, s in zip(det.boxes, det.labels, det.scores):
        colour = tuple(int(c) for c in LABEL_PALETTE[int(k) % len(LABEL_PALETTE)])
        x1, y1, x2, y2 = (int(round(v)) for v in b)
        cv2.rectangle(out, (x1, y1), (x2, y2), colour, 1)
        cv2.putText(
            out, f"{names[int(k)]} {s:.2f}", (x1, max(y1 - 2, 8)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1
        )
    return out


def run_segment(args: argparse.Namespace) -> int:
    from uavloc.instseg.rgbd_io import read_depth_png, read_rgb, write_rgb
    from uavloc.instseg.rle import encode
    from uavloc.instseg.segmenter import InstanceSegmenter
    from uavloc.segments.extraction import ExtractionConfig, extract_segments, write_segments

    intr, scale, frames = _frames(args)
    seg = InstanceSegmenter(
        args.model, score_threshold=args.score_threshold, intra_op_threads=args.threads or None
    )
    names = seg.class_names
    config = ExtractionConfig(
        score_threshold=args.score_threshold,
        min_points=args.min_points,
        voxel_m=args.voxel,
        drop_classes=() if args.keep_people else ("people", "person"),
        max_depth_m=args.max_depth,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    predictions, segments = [], []
    t_det = t_ext = 0.0
    for index, (name, stamp, rgb_path, depth_path, T_wc) in enumerate(frames):
        rgb = read_rgb(rgb_path)
        depth = read_depth_png(depth_path, scale)
        if depth.shape != rgb.shape[:2]:
            raise InputError(
                f"{depth_path}: depth {depth.shape} does not match the image {rgb.shape[:2]}; register it"
            )
        start = time.perf_counter()
        det = seg(rgb)
        t_det += time.perf_counter() - start
        start = time.perf_counter()
        found = extract_segments(det.masks, det.labels, det.scores, depth, intr.K, T_wc, rgb, config, names,
                                 timestamp_s=stamp, frame_index=index)  # fmt: skip
        t_ext += time.perf_counter() - start
        segments += found
        predictions.append(
            {
                "name": name,
                "timestamp_s": stamp,
                "detections": [
                    {
                        "bbox_xyxy": [float(v) for v in b],
                        "label": names[int(k)],
                        "score": float(s),
                        "segmentation": encode(m),
                    }  # fmt: skip
                    for b, k, s, m in zip(det.boxes, det.labels, det.scores, det.masks)
                ],
            }
        )
        if args.vis:
            (out / "vis").mkdir(exist_ok=True)
            write_rgb(out / "vis" / f"{name}.png", _overlay(rgb, det, names))
    write_json_atomic(out / "predictions.json", {"class_names": names, "frames": predictions}, indent=None)
    write_segments(out / "segments", segments, names, model=str(args.model))
    n = max(len(frames), 1)
    n_det = sum(len(p["detections"]) for p in predictions)
    print(
        f"{len(frames)} frames, {n_det} detections, {len(segments)} segments -> {out} "
        f"(detector {1000 * t_det / n:.0f} ms/frame, extraction {1000 * t_ext / n:.1f} ms/frame)"
    )
    return 0
