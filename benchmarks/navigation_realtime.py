"""The full segment loop against the wall clock (issue 9, "keep up with 200 Hz IMU + 30 Hz frames"):
Mask R-CNN-lite + extraction + SegMap descriptor + EKF on the rendered indoor testing flight.

    python benchmarks/navigation_realtime.py --maskrcnn <map segmenter.onnx> --runtime-graph <live segmenter.onnx>
        --model <segmap.onnx> [--cache data/nav_indoor/cache/p2.pkl] [--pixel-stride 2] [--speed 1]

The global map comes from the mapping flight (``--maskrcnn`` masks, cached like
navigation_indoor.py). The testing flight's images are decoded into memory first (a camera driver
delivers decoded frames), then replayed twice:

- **sequential**: every frame through the front end, one after the other (all cores to each model),
  then the EKF over them: the per-frame cost a loop without a pipeline pays, and its accuracy;
- **real time**: ``uavloc.navigation.realtime.run_realtime``, the recorded 200 Hz IMU and 30 Hz frames
  at ``--speed`` x their rate, the front end as two threads (segmenter | extraction + descriptor,
  one onnxruntime thread each) that take the newest frame and drop stale ones.

Reported: frames processed per second of flight, dropped frames, latency (capture -> update), IMU
lag (how late each IMU sample is processed), both in flight time, each stage's busy ms per frame
(wall), and position RMSE of both runs against IMU-only dead reckoning.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from benchmarks.navigation_indoor import add_room_args, flight_imu, room_segments, with_nav_set  # noqa: E402
from datasets.synth.indoor import CLASSES  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.evaluation import dead_reckoning, trajectory_errors  # noqa: E402
from uavloc.navigation.frontend import SegmentFrontEnd, load_rgbd, read_rgbd_sequence  # noqa: E402
from uavloc.navigation.maps import build_global_map, descriptor_rotation  # noqa: E402
from uavloc.navigation.outputs import write_run  # noqa: E402
from uavloc.navigation.pipeline import Navigator, run_navigation  # noqa: E402
from uavloc.navigation.realtime import CapturedFrame, run_realtime  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402
from uavloc.segments.descriptor import SegmentDescriber  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    ap.add_argument("--model", required=True, help="segmap .onnx")
    ap.add_argument("--runtime-graph", help="maskrcnn .onnx run live (default: --maskrcnn), e.g. "
                    "exported with export.inference.score_thresh=0.5")  # fmt: skip
    ap.add_argument("--pixel-stride", type=int, default=2)
    ap.add_argument("--speed", type=float, default=1.0, help="replay rate (1 = as recorded)")
    ap.add_argument("--skip-sequential", action="store_true", help="only the real-time run")
    ap.add_argument(
        "--worker-niceness", type=int, default=0, help="front-end threads' nice offset (0 = none)"
    )
    ap.add_argument(
        "--repeats", type=int, default=1, help="real-time runs (frame selection varies run to run)"
    )
    ap.add_argument(
        "--segmenter-threads", type=int, default=1,
        help="onnxruntime threads of the live segmenter (> 1: without spinning, sharing the cores)",
    )  # fmt: skip
    ap.add_argument(
        "--segmenter-workers", type=int, default=1, help="segmenter threads taking alternate frames"
    )
    ap.add_argument(
        "--reuse-max-age", type=float, default=None, help="descriptor_reuse.max_age_s (default: the config's)"
    )
    ap.add_argument(
        "--reuse-min-iou",
        type=float,
        default=None,
        help="descriptor_reuse.min_box_iou (default: the config's)",
    )
    ap.add_argument(
        "--descriptor-reuse", action="store_true",
        help="reuse recent descriptors of unchanged views (NavigationConfig.descriptor_reuse, off by default)",
    )  # fmt: skip
    ap.add_argument("--runs-out", help="write each real-time run (trajectory, diagnostics) to DIR/run<k>")
    args = ap.parse_args()
    if not args.maskrcnn:
        ap.error("--maskrcnn is required (the live loop needs a segmenter)")
    print(f"machine: {machine()}")
    mapping, _, camera, _ = room_segments(args)
    seq = Path(args.root) / "room000_testing"
    items, camera, scale = read_rgbd_sequence(seq)
    captured = []
    T_wc = []
    for it in items:
        rgb, depth = load_rgbd(it, scale)
        captured.append(CapturedFrame(it.t, rgb, depth))
        T_wc.append(it.T_wc)
    imu, truth, _ = flight_imu([f.t for f in captured], np.stack(T_wc))
    t_imu = imu.seconds()
    p_dr, q_dr = dead_reckoning(imu, t_imu, truth.p[0], truth.v[0], truth.q[0])
    dr = trajectory_errors(t_imu, p_dr, q_dr, truth)["position_rmse_m"]

    map_describer = SegmentDescriber(args.model)
    for f in mapping:  # world-oriented points (descriptor_frame "world") with the mapping poses
        f.descriptors = map_describer.describe(f.segments(descriptor_rotation("world", f.T_wc)))
    gmap = build_global_map(mapping, meta={"class_names": CLASSES})  # structure_classes look here
    graph = args.runtime_graph or args.maskrcnn
    extraction = {"pixel_stride": args.pixel_stride}

    reuse = dataclasses.replace(NavigationConfig().descriptor_reuse, enabled=args.descriptor_reuse)
    if args.reuse_max_age is not None:
        reuse = dataclasses.replace(reuse, max_age_s=args.reuse_max_age)
    if args.reuse_min_iou is not None:
        reuse = dataclasses.replace(reuse, min_box_iou=args.reuse_min_iou)

    nav_config = with_nav_set(NavigationConfig(descriptor_reuse=reuse), args)
    current: list[Navigator] = []

    def navigator(describe=None) -> Navigator:
        nav = Navigator(gmap, camera, T_BC_FORWARD, nav_config, describe)
        nav.initialize(0.0, truth.p[0], truth.v[0], truth.q[0])
        current[:] = [nav]  # the live front end rotates the points with this filter's attitude
        return nav

    # sequential: each model with both cores, every frame
    if not args.skip_sequential:
        seq_row = _sequential(args, graph, camera, extraction, captured, navigator, imu, t_imu, truth, reuse)
    # real time: one onnxruntime thread per model, two front-end threads + the main (IMU, EKF) thread
    live = SegmentFrontEnd.from_onnx(graph, camera, extraction, intra_op_threads=args.segmenter_threads,
                                     spin=args.segmenter_threads == 1)  # fmt: skip
    live_describer = SegmentDescriber(args.model, intra_op_threads=1)
    described = [0]

    def describe_counted(segments):
        described[0] += len(segments)
        return live_describer.describe(segments)

    stages = live.stages(
        describe_counted,
        reuse,
        lambda: current[0].current_descriptor_rotation(),
        skip_labels=navigator().structure_labels,
        segment_every=nav_config.segment_every,
        reused_mask_erode_px=nav_config.reused_mask_erode_px,
    )  # structure is fitted, not described
    rows = []
    for _ in range(args.repeats):
        described[0] = 0
        live.mask_counts.update(segmented=0, reused=0)
        res = run_realtime(navigator(), imu, t_imu, captured, stages, args.speed, args.worker_niceness,
                           stage_workers=[args.segmenter_workers, 1],
                           fill=live.fill_stage if nav_config.fill_dropped_frames else None)  # fmt: skip
        st = res.stats
        n_segments = int(sum(r["n_segments"] for r in res.diagnostics))
        lat, lag = st["latency_s"], st["imu_lag_s"]
        rmse = trajectory_errors(t_imu, res.p, res.q, truth)["position_rmse_m"]
        if args.runs_out:
            write_run(Path(args.runs_out) / f"run{len(rows)}", res, 0, {"stats": st, "position_rmse_m": rmse})
        rows.append([st["frames_offered"], st["frames_processed"], f"{st['processed_hz']:.1f}", st["frames_dropped"],
                     st["frames_stale"], int(sum(bool(r["accepted"]) for r in res.diagnostics)),
                     " | ".join(f"{v:.1f}" for v in st["stage_ms"]),
                     " / ".join(f"{1000 * lat[k]:.0f}" for k in ("median", "p95", "max")),
                     " / ".join(f"{1000 * lag[k]:.1f}" for k in ("median", "p99", "max")), f"{rmse:.3f}",
                     f"{n_segments / max(len(res.diagnostics), 1):.1f} / {described[0] / max(st['frames_processed'], 1):.1f}",
                     f"{live.mask_counts['segmented']} / {live.mask_counts['reused']} / {st['frames_filled']}"])  # fmt: skip
    span = float(t_imu[-1] - t_imu[0])
    print(f"testing flight: {span:.1f} s, {len(captured)} frames at 30 Hz, IMU {len(t_imu)} samples at 200 Hz; "
          f"map {len(gmap)} segments; live segmenter {Path(graph).name}, pixel stride {args.pixel_stride}; "
          f"descriptor reuse {reuse}; segmenter on 1 frame in {nav_config.segment_every}, frames it has "
          f"no time for {'filled' if nav_config.fill_dropped_frames else 'dropped'} (reused structure "
          f"masks eroded {nav_config.reused_mask_erode_px} px)")  # fmt: skip
    if not args.skip_sequential:
        print_table(
            "Sequential front end (every frame, 2 threads per model), ms per frame",
            [
                "segmenter",
                "extraction",
                "descriptor",
                "matching + EKF",
                "frames/s",
                "pos RMSE m",
                "segments described / reused",
            ],
            [seq_row],
        )
    print_table(
        f"Real time at {args.speed:g}x (run_realtime, {args.segmenter_workers} segmenter worker(s) of "
        f"{args.segmenter_threads} onnxruntime thread(s), 1 descriptor thread, worker niceness "
        f"{args.worker_niceness}); IMU only: RMSE {dr:.3f} m; latency and IMU lag in flight ms",
        ["frames offered", "processed", "processed Hz", "dropped", "stale", "updates accepted",
         "stage ms (segment | extract+describe)",
         "latency ms median / p95 / max", "IMU lag ms median / p99 / max", "pos RMSE m",
         "segments / described per frame", "segmented / masks reused / filled"],
        rows,
    )  # fmt: skip


def _sequential(args, graph, camera, extraction, captured, navigator, imu, t_imu, truth, reuse) -> list[str]:
    """Every frame through the front end in turn, then the EKF over them: one table row."""
    front = SegmentFrontEnd.from_onnx(graph, camera, extraction)
    describer = SegmentDescriber(args.model)
    busy = {"segmenter": 0.0, "extraction": 0.0, "descriptor": 0.0}
    computed = [0]

    def describe(segments):  # called by the navigator (predicted attitude), timed apart from the loop
        start = time.perf_counter()
        out = describer.describe(segments)
        busy["descriptor"] += time.perf_counter() - start
        computed[0] += len(segments)
        return out

    frames = []
    for c in captured:
        s0 = time.perf_counter()
        out = front.masks(c.rgb)
        s1 = time.perf_counter()
        frames.append(front.segments_from_masks(out, c.rgb, c.depth_m, c.t))
        s2 = time.perf_counter()
        for k, d in zip(busy, (s1 - s0, s2 - s1)):
            busy[k] += d
    seq_res = run_navigation(navigator(describe), imu, t_imu, frames)
    seq_ms = {k: 1000 * v / len(captured) for k, v in busy.items()}
    loop_ms = 1000 * seq_res.stats["frame_s"] / max(len(seq_res.diagnostics), 1) - seq_ms["descriptor"]
    reused = sum(len(f) for f in frames) - computed[0]
    seq_fps = 1000.0 / (sum(seq_ms.values()) + loop_ms)
    seq_rmse = trajectory_errors(t_imu, seq_res.p, seq_res.q, truth)["position_rmse_m"]
    return [f"{seq_ms['segmenter']:.1f}", f"{seq_ms['extraction']:.1f}", f"{seq_ms['descriptor']:.1f}",
            f"{loop_ms:.1f}", f"{seq_fps:.1f}", f"{seq_rmse:.3f}", f"{computed[0]} / {reused}"]  # fmt: skip


if __name__ == "__main__":
    main()
