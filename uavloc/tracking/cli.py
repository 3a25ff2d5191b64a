"""``uavloc track``: tracking on one stream, or the full two-camera detect-track-triangulate-PTZ pipeline;
``uavloc track-degrade``: detector-like MOT detections from ground-truth labels (seeded).

Inputs per camera: a MOT detection file (``--detections``, e.g. from ``uavloc detect``) or a detector
model run on frames (``--model`` + ``--video``). ``--video`` with ``--detections`` feeds BoT-SORT's
camera-motion compensation. One camera: tracks to ``--out``, metrics with ``--gt``. Two cameras: a rig
JSON (``--rig``, from :func:`uavloc.stereo.rig.save_rig`, optional ``ptz`` mount) and ``--out-dir``.
``--arena fixed|random`` runs the simulated 8 m x 4 m arena instead of files.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from uavloc.errors import ConfigError, DataError, InputError
from uavloc.io_atomic import atomic_text_file, write_json_atomic

__all__ = ["add_parser"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "track", help="ByteTrack/BoT-SORT tracking; with two cameras: triangulation + PTZ commands"
    )
    p.add_argument(
        "--tracker", default="botsort", help="bytetrack | botsort | a tracker YAML (default botsort)"
    )
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a tracker key")
    p.add_argument(
        "--detections", action="append", default=[], help="MOT detection CSV per camera (1-based frames)"
    )
    p.add_argument("--model", help="detector .onnx (uavloc.detect); runs on --video frames")
    p.add_argument(
        "--video", action="append", default=[], help="video per camera (frames for the detector / GMC)"
    )
    p.add_argument("--out", help="one camera: output MOT track file")
    p.add_argument(
        "--gt", help="one camera: ground truth (MOT CSV or Halmstad *_LABELS.csv) to evaluate against"
    )
    p.add_argument("--long-track-frames", type=int, default=30, help="LTMR threshold in frames (default 30)")
    p.add_argument("--rig", help="two cameras: rig JSON (cameras, optional ptz mount)")
    p.add_argument("--out-dir", help="two cameras / arena: folder for tracks, points, commands, latency log")
    p.add_argument("--gate-m", type=float, default=0.3, help="triangulation distance gate in metres")
    p.add_argument("--undershoot", type=float, default=0.4, help="PTZ zoom undershoot factor (0, 1]")
    p.add_argument("--arena", choices=("fixed", "random"), help="run the simulated arena instead of files")
    p.add_argument("--duration-s", type=float, default=40.0, help="arena run length")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run_track)

    d = sub.add_parser(
        "track-degrade", help="detector-like MOT detections from Halmstad labels (seeded noise)"
    )
    d.add_argument("--labels", required=True, help="Halmstad labels/<clip>_LABELS.csv")
    d.add_argument("--image-size", default="640x512", help="WxH of the clip (IR clips: 320x256)")
    d.add_argument("--out", required=True, help="output MOT CSV (frames 1-based)")
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=run_degrade)


def _overrides(items: list[str]) -> dict:
    import yaml

    out = {}
    for it in items:
        if "=" not in it:
            raise ConfigError(f"--set {it!r}: use KEY=VALUE, e.g. --set track_buffer=60")
        k, v = it.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def _tracker(args):
    from uavloc.tracking.run import load_tracker_config, make_tracker

    return make_tracker(load_tracker_config(args.tracker, **_overrides(args.set)))


def _frames_of_video(path: str):
    import cv2

    if not Path(path).is_file():
        raise DataError(f"{path}: no such video; pass --video with a readable file")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"{path}: OpenCV cannot open this video (codec?); convert it to H.264 MP4")
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    cap.release()


def _read_gt(path: str):
    from uavloc.tracking.halmstad import read_halmstad_labels
    from uavloc.tracking.motfile import MotRows, read_mot

    p = Path(path)
    if p.is_file() and p.read_text()[:6] == "frame,":
        gt = read_halmstad_labels(p)  # 0-based frames -> MOT's 1-based
        return MotRows(gt.frame + 1, gt.ids, gt.boxes, gt.scores, gt.classes)
    return read_mot(p)


class _MotDetector:
    """``detect(frame_number)`` from a MOT file: lets recorded detections drive the live pipeline."""

    def __init__(self, rows):
        self.rows = rows

    def detect(self, frame_number):
        return self.rows.at(int(frame_number))


def run_track(args: argparse.Namespace) -> int:
    if args.arena:
        return _run_arena(args)
    n = max(len(args.detections), len(args.video) if args.model else 0)
    if n == 0:
        raise InputError(
            "uavloc track: pass --detections FILE (per camera), or --model M.onnx with --video FILE"
        )
    if n == 1:
        return _run_single(args)
    if n == 2:
        return _run_stereo(args)
    raise InputError(f"uavloc track: got {n} camera streams; use 1 (tracking) or 2 (stereo)")


def _single_stream(args):
    """Yield (frame_number, boxes, scores, classes, image or None) for camera 0."""
    from uavloc.tracking.motfile import read_mot
    from uavloc.tracking.pipeline import as_boxes_scores_classes

    if args.detections:
        det = read_mot(args.detections[0])
        images = _frames_of_video(args.video[0]) if args.video else None
        last = int(det.frame.max()) if len(det) else 0
        for f in range(1, last + 1):
            b, s, c = det.at(f)
            yield f, b, s, c, (next(images, None) if images is not None else None)
        return
    from uavloc.detect import Detector

    detector = Detector(args.model)
    for i, image in enumerate(_frames_of_video(args.video[0])):
        b, s, c = as_boxes_scores_classes(detector.detect(image))
        yield i + 1, b, s, c, image


def _run_single(args) -> int:
    from uavloc.tracking.motfile import MotRows, write_mot
    from uavloc.tracking.single_target import single_target_metrics

    tracker = _tracker(args)
    rows, det_frames, times = [], [], []
    for f, b, s, c, image in _single_stream(args):
        if len(b):
            det_frames.append(f)
        t0 = time.perf_counter()
        out = tracker.update(b, s, c, image=image)
        times.append(time.perf_counter() - t0)
        if len(out):
            rows.append((np.full(len(out), f), out.ids, out.boxes, out.scores, out.classes))
    tracks = MotRows(*(np.concatenate([r[k] for r in rows]) for k in range(5))) if rows else MotRows.empty()
    if args.out:
        write_mot(args.out, tracks)
    st = single_target_metrics(tracks.frame, tracks.ids, np.array(det_frames), args.long_track_frames)
    print(
        f"{len(times)} frames, {len(np.unique(tracks.ids))} track ids, tracker update {1e3 * np.median(times):.3f} ms/frame (median)"
    )
    print(f"NOT {st.NOT}  TL {st.TL}  ATL {st.ATL:.2f}  MR {st.MR:.2f}%  LTMR {st.LTMR:.2f}%")
    if args.gt:
        from uavloc.tracking.mot_metrics import mot_metrics

        m = mot_metrics(_read_gt(args.gt).as_mot6(), tracks.as_mot6())
        print("  ".join(f"{k} {v:.4f}" for k, v in m.items()))
    return 0


def _load_rig(path: str):
    from uavloc.ptz.commands import PTZMount
    from uavloc.stereo.rig import load_rig

    cams, d = load_rig(path)
    mount = None
    if "ptz" in d:
        ptz = d["ptz"]
        try:
            if "R_bw" in ptz:
                mount = PTZMount(np.asarray(ptz["position"], float), np.asarray(ptz["R_bw"], float))
            else:
                mount = PTZMount.facing(ptz["position"], np.deg2rad(float(ptz.get("yaw_deg", 0.0))))
        except (KeyError, TypeError, ValueError):
            raise DataError(f"{path}: ptz needs position [x, y, z] and R_bw (3x3) or yaw_deg") from None
    return cams, mount


def _run_stereo(args) -> int:
    from uavloc.tracking.motfile import read_mot

    if not args.rig or not args.out_dir:
        raise InputError("uavloc track with two cameras needs --rig RIG.json and --out-dir DIR")
    cams, mount = _load_rig(args.rig)
    if len(cams) != 2:
        raise DataError(f"{args.rig}: holds {len(cams)} cameras; two streams need a rig of 2")
    if args.detections:
        rows = [read_mot(p) for p in args.detections]
        detectors = [_MotDetector(r) for r in rows]
        last = max(int(r.frame.max()) if len(r) else 0 for r in rows)
        # recorded detections drive the pipeline by frame number (no images: BoT-SORT runs without GMC)
        frames = ((f / 30.0, [f, f]) for f in range(1, last + 1))
    else:
        from uavloc.detect import Detector

        det = Detector(args.model)
        detectors = [det, det]
        vids = [_frames_of_video(v) for v in args.video]
        frames = ((k / 30.0, list(pair)) for k, pair in enumerate(zip(*vids)))
    return _run_pipeline(args, cams, mount, detectors, frames)


def _run_arena(args) -> int:
    from uavloc.ptz.arena import Arena, ArenaConfig, ArenaDetector

    if not args.out_dir:
        raise InputError("uavloc track --arena needs --out-dir DIR")
    arena = Arena(ArenaConfig(path=args.arena, duration_s=args.duration_s, seed=args.seed))
    detectors = [ArenaDetector(arena, j, seed=args.seed) for j in range(2)]
    frames = ((t, [k, k]) for k, t in enumerate(arena.times))
    return _run_pipeline(args, arena.cameras, arena.mount, detectors, frames, arena=arena)


def _run_pipeline(args, cams, mount, detectors, frames, arena=None) -> int:
    from uavloc.ptz.arena import drone_corners
    from uavloc.ptz.simulator import PTZCameraSim, success_rate
    from uavloc.tracking.pipeline import PipelineConfig, StereoTrackingPipeline

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = PipelineConfig(gate_m=args.gate_m, undershoot=args.undershoot)
    pipe = StereoTrackingPipeline(detectors, cams, [_tracker(args), _tracker(args)], mount, config=cfg)
    res = pipe.run(frames)
    with atomic_text_file(out / "points.csv") as fh:
        fh.write("frame,t_s,x_m,y_m,z_m\n")
        for r in res:
            for X in r.points:
                fh.write(f"{r.index},{r.timestamp_s:.4f},{X[0]:.4f},{X[1]:.4f},{X[2]:.4f}\n")
    with atomic_text_file(out / "ptz_commands.csv") as fh:
        fh.write("frame,t_s,pan_deg,tilt_deg,distance_m,zoom_scale\n")
        for r in res:
            if r.command is not None:
                c = r.command
                fh.write(
                    f"{r.index},{r.timestamp_s:.4f},{np.rad2deg(c.pan_rad):.3f},{np.rad2deg(c.tilt_rad):.3f},{c.distance_m:.4f},{c.zoom_scale:.3f}\n"
                )
    with atomic_text_file(out / "latency.jsonl") as fh:
        for rec in pipe.log:
            fh.write(json.dumps(rec) + "\n")
    e2e = [r.latency_ms["e2e_ms"] for r in res if "e2e_ms" in r.latency_ms]
    summary = {
        "frames": len(res),
        "frames_with_point": int(sum(len(r.points) > 0 for r in res)),
        "commands": len(e2e),
        "median_e2e_ms": float(np.median(e2e)) if e2e else None,
        "median_detect_ms": float(np.median([r.latency_ms["detect_max_ms"] for r in res])) if res else None,
        "median_track_ms": float(np.median([r.latency_ms["track_ms"] for r in res])) if res else None,
    }
    if arena is not None:
        from uavloc.stereo.triangulation import error_3d

        hit = [r for r in res if len(r.points)]
        if hit:
            e = error_3d(np.array([r.points[0] for r in hit]), arena.positions[[r.index for r in hit]])
            summary.update({f"median_{k}_mm": 1e3 * float(np.median(v)) for k, v in e.items()})
        sim = PTZCameraSim(arena.mount)
        seen = []
        for r in res:
            if r.command is not None and "e2e_ms" in r.latency_ms:  # sent (not superseded)
                sim.command(r.command, r.timestamp_s + r.latency_ms["e2e_ms"] / 1e3)
            sim.advance(r.timestamp_s)
            seen.append(sim.sees(drone_corners(arena.positions[r.index])[0]))
        summary["recall"] = len(hit) / len(res)
        summary["ptz_success_rate"] = success_rate(seen)
    write_json_atomic(out / "summary.json", summary)
    print(json.dumps(summary, indent=1))
    return 0


def run_degrade(args: argparse.Namespace) -> int:
    from uavloc.tracking.halmstad import degrade, read_halmstad_labels
    from uavloc.tracking.motfile import MotRows, write_mot

    try:
        w, h = (int(v) for v in args.image_size.lower().split("x"))
    except ValueError:
        raise InputError(f"--image-size {args.image_size!r}: use WxH, e.g. 640x512") from None
    det = degrade(read_halmstad_labels(args.labels), (w, h), seed=args.seed)
    write_mot(args.out, MotRows(det.frame + 1, det.ids, det.boxes, det.scores, det.classes))
    print(f"{len(det)} detections over {len(np.unique(det.frame))} frames -> {args.out}")
    return 0
