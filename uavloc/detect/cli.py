"""``uavloc detect --model det.onnx <video | image folder | images...>``: MOT-format detections + annotated video."""

from __future__ import annotations

import argparse
import time

from uavloc.detect.detector import Detector
from uavloc.detect.mot import MotWriter
from uavloc.detect.tiling import TileConfig
from uavloc.detect.video import AnnotatedVideoWriter, draw_detections, frame_rate, iter_frames


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("detect", help="detect small aerial targets in a video or images with a yolo model")
    p.add_argument("inputs", nargs="+", help="one video file, or image files / folders of images")
    p.add_argument("--model", required=True, help="yolo .onnx from `python -m export experiment=detect_*`")
    p.add_argument("--out", required=True, help="MOT CSV to write (frame,id,x,y,w,h,conf,class,visibility)")
    p.add_argument("--video", help="also write an annotated video here (.mp4)")
    p.add_argument("--conf", type=float, default=0.25, help="confidence threshold (default 0.25)")
    p.add_argument("--iou", type=float, default=0.6, help="NMS IoU threshold (default 0.6)")
    p.add_argument("--max-det", type=int, default=300, help="detections per frame at most")
    p.add_argument(
        "--image-size", type=int, help="network input side (dynamic-size models; default: trained size)"
    )
    p.add_argument(
        "--tile", type=int, help="sliced inference with tiles of this many px (frames larger than it)"
    )
    p.add_argument("--tile-overlap", type=float, default=0.2, help="tile overlap fraction (default 0.2)")
    p.add_argument("--no-full-frame", action="store_true", help="with --tile: skip the whole-frame pass")
    p.add_argument("--agnostic-nms", action="store_true", help="NMS across classes")
    p.add_argument("--threads", type=int, help="onnxruntime intra-op threads")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    tiles = (
        TileConfig(size=args.tile, overlap=args.tile_overlap, full_frame=not args.no_full_frame)
        if args.tile
        else None
    )
    detector = Detector(
        args.model, conf_threshold=args.conf, iou_threshold=args.iou, max_detections=args.max_det,
        image_size=args.image_size, tiles=tiles, agnostic_nms=args.agnostic_nms, threads=args.threads,
    )  # fmt: skip
    video = AnnotatedVideoWriter(args.video, frame_rate(args.inputs)) if args.video else None
    frames = boxes = 0
    seconds = 0.0
    try:
        with MotWriter(args.out) as mot:
            for number, _, image in iter_frames(args.inputs, args.max_frames):
                start = time.perf_counter()
                found = detector.detect(image)
                seconds += time.perf_counter() - start
                mot.write(number, found)
                if video is not None:
                    video.write(draw_detections(image, found))
                frames += 1
                boxes += len(found)
    except BaseException:
        if video is not None:
            video.abort()
        raise
    if video is not None:
        video.close()
    rate = frames / seconds if seconds > 0 else float("inf")
    print(f"{frames} frames, {boxes} detections -> {args.out} ({rate:.1f} frames/s detection)")
    if args.video:
        print(f"annotated video -> {args.video}")
    return 0
