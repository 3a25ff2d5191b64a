"""``uavloc build-map`` and ``uavloc navigate``: the segment map and the segment-EKF loop from the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from uavloc.cli_args import parse_pose7
from uavloc.errors import InputError

__all__ = ["add_parser"]


STRIDE_HELP = "segment extraction samples every n-th pixel (1 = all; 2 is ~4x faster, see docs/navigation.md)"


def add_parser(sub: argparse._SubParsersAction) -> None:
    b = sub.add_parser("build-map", help="global segment map from mapping frames with reference poses")
    bsrc = b.add_mutually_exclusive_group(required=True)
    bsrc.add_argument("--segments", help="frame-segments .npz of the mapping run (with T_wc per frame)")
    bsrc.add_argument(
        "--frames", help="RGB-D mapping sequence (rgb/, depth/, intrinsics.json, poses.csv = T_wc)"
    )
    b.add_argument("--segmenter", help="maskrcnn .onnx (with --frames)")
    b.add_argument("--descriptor", help="segmap .onnx (else the descriptors stored in the file are used)")
    b.add_argument(
        "--merge-radius", type=float, default=0.5, help="m; merges observations without instance ids"
    )
    b.add_argument("--pixel-stride", type=int, default=1, help=STRIDE_HELP)
    b.add_argument(
        "--descriptor-frame", choices=("world", "camera"), default="world",  # maps.DESCRIPTOR_FRAMES
        help="orientation of the points --descriptor sees: world (z up, as SegMap trains; the default) or "
        "camera; navigate's descriptor_frame must agree",
    )  # fmt: skip
    b.add_argument("--out", required=True, help="output map .npz")
    b.set_defaults(func=run_build_map)

    n = sub.add_parser("navigate", help="segment-based localisation: IMU + segments -> EKF trajectory")
    n.add_argument("--map", required=True, help="global segment map .npz (uavloc build-map)")
    n.add_argument(
        "--imu", required=True, help="EuRoC imu0/data.csv or its folder; a sensor.yaml beside it gives T_BS"
    )
    src = n.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--frames", help="RGB-D sequence (rgb/, depth/, intrinsics.json, poses.csv); needs --segmenter"
    )
    src.add_argument("--segments", help="frame-segments .npz (segments already extracted)")
    n.add_argument("--segmenter", help="maskrcnn .onnx (with --frames)")
    n.add_argument("--descriptor", help="segmap .onnx (else the descriptors in --segments are used)")
    n.add_argument("--pixel-stride", type=int, default=1, help=STRIDE_HELP)
    n.add_argument("--groundtruth", help="EuRoC ground-truth CSV: initial state and error statistics")
    n.add_argument(
        "--init", help="initial body state 'x,y,z,qw,qx,qy,qz' (world, m) when there is no ground truth"
    )
    n.add_argument(
        "--camera-to-body", default="forward", help="'forward' (FRD body, camera along x) or a JSON 4x4 T_bc"
    )
    n.add_argument("--config", help="navigation config (JSON or YAML); see docs/navigation.md")
    n.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config override, e.g. match.k=3"
    )
    n.add_argument(
        "--realtime",
        action="store_true",
        help="replay the sensors against the wall clock: the front end in two threads takes the newest "
        "frame and drops stale ones (with --frames; see docs/navigation.md)",
    )
    n.add_argument("--speed", type=float, default=1.0, help="--realtime replay rate (1 = as recorded)")
    n.add_argument(
        "--segmenter-workers", type=int, default=1,
        help="--realtime segmenter threads taking alternate frames (helps only with spare cores: docs/navigation.md)",
    )  # fmt: skip
    n.add_argument("--out", required=True, help="output folder")
    n.add_argument("--no-plots", action="store_true")
    n.set_defaults(func=run_navigate)


def _describer(path: str | None):
    if path is None:
        return None
    from uavloc.segments.descriptor import SegmentDescriber

    return SegmentDescriber(path).describe


def run_build_map(args: argparse.Namespace) -> int:
    from .frames_io import load_frames
    from .maps import build_global_map, descriptor_rotation

    class_names = None
    if args.segments:
        frames, camera, _ = load_frames(args.segments)
    else:
        frames, camera, _, class_names = _frames_from_rgbd(args.frames, args.segmenter, args.pixel_stride)
    describe = _describer(args.descriptor)
    for f in frames:
        if describe is not None:  # a frame without segments gets a [0, D] array
            R = descriptor_rotation(args.descriptor_frame, f.T_wc)
            f.descriptors = np.asarray(describe(f.segments(R)), dtype=np.float32)
        elif f.descriptors is None:
            raise InputError(
                f"{args.segments or args.frames}: segments have no descriptors; pass --descriptor segmap.onnx"
            )
    gmap = build_global_map(
        frames,
        merge_radius_m=args.merge_radius,
        meta={
            "descriptor": args.descriptor or "stored",
            "camera": camera.to_dict(),
            **({"descriptor_frame": args.descriptor_frame} if args.descriptor else {}),
            **({"class_names": list(class_names)} if class_names else {}),  # structure_classes look here
        },  # fmt: skip
    )
    gmap.save(args.out)
    print(
        f"global map: {len(gmap)} segments from {sum(len(f) for f in frames)} observations in {len(frames)} frames -> {args.out}"
    )
    return 0


def _T_bc(text: str) -> np.ndarray:
    from .synthetic_scene import T_BC_FORWARD

    if text == "forward":
        return T_BC_FORWARD.copy()
    try:
        T = np.asarray(json.loads(text), dtype=np.float64)
    except (json.JSONDecodeError, ValueError):
        raise InputError(f"--camera-to-body {text!r}: give 'forward' or a JSON 4x4 matrix") from None
    if T.shape != (4, 4):
        raise InputError(f"--camera-to-body must be 4x4, got shape {T.shape}")
    return T


def _frames_from_rgbd(folder: str, segmenter: str | None, pixel_stride: int = 1):
    from .frontend import SegmentFrontEnd, frames_from_sequence, read_rgbd_sequence

    if not segmenter:
        raise InputError(
            "--frames needs --segmenter maskrcnn.onnx (or pass --segments with extracted segments)"
        )
    _, camera, _ = read_rgbd_sequence(folder)
    front = SegmentFrontEnd.from_onnx(segmenter, camera, {"pixel_stride": pixel_stride})
    frames, camera = frames_from_sequence(folder, front)
    return frames, camera, 0, front.class_names


def _captured_rgbd(folder: str, segmenter: str, pixel_stride: int):
    """An RGB-D sequence decoded into ``CapturedFrame`` s, and a one-thread front end for it."""
    from .frontend import SegmentFrontEnd, load_rgbd, read_rgbd_sequence
    from .realtime import CapturedFrame

    items, camera, scale = read_rgbd_sequence(folder)
    captured = [CapturedFrame(it.t, *load_rgbd(it, scale)) for it in items]
    front = SegmentFrontEnd.from_onnx(segmenter, camera, {"pixel_stride": pixel_stride}, intra_op_threads=1)
    return captured, camera, front


def _sensor_yaml(imu_path: Path) -> Path | None:
    folder = imu_path if imu_path.is_dir() else imu_path.parent
    for cand in (folder / "sensor.yaml", folder / "imu0" / "sensor.yaml"):
        if cand.is_file():
            return cand
    return None


def run_navigate(args: argparse.Namespace) -> int:
    from uavloc.imu import ImuCalibration, read_euroc_groundtruth, read_euroc_imu, read_imu_sensor_yaml
    from uavloc.imu.synthetic import Trajectory
    from uavloc.segments.descriptor import SegmentDescriber

    from .config import load_navigation_config, parse_overrides
    from .evaluation import dead_reckoning, trajectory_errors
    from .frames_io import load_frames
    from .maps import SegmentMap
    from .outputs import plot_run, write_run
    from .pipeline import Navigator, run_navigation

    cfg = load_navigation_config(args.config, parse_overrides(args.set))
    init = parse_pose7(args.init, "--init") if args.init and not args.groundtruth else None
    if init is None and not args.groundtruth:
        raise InputError("no initial state: pass --groundtruth gt.csv or --init x,y,z,qw,qx,qy,qz")
    gmap = SegmentMap.load(args.map)
    if args.realtime and not (args.frames and args.segmenter and args.descriptor):
        raise InputError("--realtime runs the front end live: pass --frames, --segmenter and --descriptor")
    if args.segmenter_workers < 1:
        raise InputError(f"--segmenter-workers {args.segmenter_workers}: give 1 or more threads")
    describe = None if args.realtime else _describer(args.descriptor)
    if args.realtime:  # decoded into memory first, as a camera driver delivers them
        captured, camera, front = _captured_rgbd(args.frames, args.segmenter, args.pixel_stride)
        frames, t0_frames = [], 0
    elif args.segments:
        frames, camera, t0_frames = load_frames(args.segments)
    else:
        frames, camera, t0_frames, _ = _frames_from_rgbd(args.frames, args.segmenter, args.pixel_stride)
        for f in frames:  # the sequence's poses are for mapping runs; navigation must not see them
            f.T_wc = None
    imu = read_euroc_imu(args.imu)
    yaml_path = _sensor_yaml(Path(args.imu))
    if yaml_path is not None:  # the IMU -> body mount of the sequence (EuRoC: T_BS)
        imu = ImuCalibration.from_sensor_info(read_imu_sensor_yaml(yaml_path)).apply(imu)
    if describe is not None:  # a descriptor model given: it replaces any stored descriptors
        for f in frames:
            f.descriptors = None
    gt = read_euroc_groundtruth(args.groundtruth) if args.groundtruth else None
    t0_ns = int(gt.t_ns[0]) if gt is not None else int(imu.t_ns[0])
    imu = imu.slice_time(t0_ns, imu.t_ns[-1] + 1)
    t_imu = imu.seconds(t0_ns)
    for f in frames if not args.realtime else captured:  # frame times are relative to their own origin
        f.t = f.t + (t0_frames - t0_ns) * 1e-9
    T_bc = _T_bc(args.camera_to_body)
    nav = Navigator(gmap, camera, T_bc, cfg, describe)
    if gt is not None:
        p0, q0 = gt.p[0], gt.q[0]
        v0 = gt.v[0] if np.all(np.isfinite(gt.v[0])) else np.zeros(3)
    else:
        (p0, q0), v0 = init, np.zeros(3)
    nav.initialize(0.0, p0, v0, q0)
    if args.realtime:
        from .realtime import run_realtime

        describer = SegmentDescriber(args.descriptor, intra_op_threads=1)
        stages = front.stages(describer.describe, cfg.descriptor_reuse, nav.current_descriptor_rotation,
                              skip_labels=nav.structure_labels, segment_every=cfg.segment_every,
                              reused_mask_erode_px=cfg.reused_mask_erode_px)  # fmt: skip
        res = run_realtime(nav, imu, t_imu, captured, stages, speed=args.speed,
                           stage_workers=[args.segmenter_workers, 1],
                           fill=front.fill_stage if cfg.fill_dropped_frames else None)  # fmt: skip
    else:
        res = run_navigation(nav, imu, t_imu, frames)
    summary = {"config": cfg.to_dict(), "stats": res.stats, "map_segments": len(gmap)}
    kinds = [r["kind"] for r in res.diagnostics]
    summary["updates"] = {k: kinds.count(k) for k in ("pose", "landmarks", "none")}
    summary["accepted"] = int(sum(bool(r["accepted"]) for r in res.diagnostics))
    n_m = sum(r["n_matches"] for r in res.diagnostics)
    summary["match_precision"] = sum(r["n_correct"] for r in res.diagnostics) / n_m if n_m else None
    gt_p = dr = None
    if gt is not None:
        truth = Trajectory.from_groundtruth(gt, t0_ns)
        inside = t_imu <= truth.t[-1]
        err = trajectory_errors(t_imu[inside], res.p[inside], res.q[inside], truth)
        summary["errors"] = {k: v for k, v in err.items() if not isinstance(v, np.ndarray)}
        gt_p = truth.resample(np.clip(t_imu, truth.t[0], truth.t[-1])).p
        dr, dq = dead_reckoning(imu, t_imu, p0, v0, q0)
        summary["imu_only_final_error_m"] = float(np.linalg.norm(dr[inside][-1] - gt_p[inside][-1]))
    paths = write_run(args.out, res, t0_ns, summary)
    plots = [] if args.no_plots else plot_run(Path(args.out) / "plots", res, gt_p, dr)
    if args.realtime:
        st = res.stats
        line = (f"real time: {st['frames_processed']} of {st['frames_offered']} frames processed "
                f"({st['processed_hz']:.1f} Hz), latency median {1000 * st['latency_s']['median']:.0f} ms, "
                f"IMU lag p99 {1000 * st['imu_lag_s']['p99']:.1f} ms, {summary['accepted']} updates accepted")  # fmt: skip
    else:
        line = f"{len(res.diagnostics)} frames, {summary['accepted']} updates accepted, back end {res.stats['realtime_factor']:.1f}x real time"
    if "errors" in summary:
        line += f"; position RMSE {summary['errors']['position_rmse_m']:.3f} m"
    print(line)
    print(
        f"wrote {', '.join(str(p) for p in paths.values())}" + (f" and {len(plots)} plots" if plots else "")
    )
    return 0
