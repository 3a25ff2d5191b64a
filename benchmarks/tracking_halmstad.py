"""The paper's Table 2 (NOT, TL, ATL, MR, LTMR) for ByteTrack and BoT-SORT on the real Halmstad clips.

    python benchmarks/tracking_halmstad.py [--clips N] [--no-video] [--seed 0] [--detections DIR | --model det.onnx] [--json out.json]

Every single-target clip of ../shared/data/halmstad (a clip whose labels never hold two boxes in a
frame) is tracked by both trackers. Detections: MOT files from a detector (``--detections DIR`` with
``<clip>.txt``, 1-based frames, e.g. written by ``uavloc detect``), or else the seeded degradation of
the ground truth (``uavloc.tracking.halmstad.degrade``: jitter, bursty misses, false positives,
low-score frames, splits). BoT-SORT gets the decoded video frames for camera-motion compensation
unless ``--no-video``. Pooled as Table 2: NOT summed over clips, TL the longest trajectory, ATL over
all trajectories, MR/LTMR over all frames with a detection; MOTA/IDF1 (py-motmetrics) and HOTA
(TrackEval, when installed) pooled over clips.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.tracking import make_tracker, read_mot, single_target_metrics, track_sequence  # noqa: E402
from uavloc.tracking.halmstad import degrade, read_halmstad_labels, single_target_clips  # noqa: E402
from uavloc.tracking.mot_metrics import mot_metrics_many  # noqa: E402
from uavloc.tracking.motfile import MotRows  # noqa: E402
from uavloc.tracking.single_target import pool_single_target  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "halmstad"


def frames_of(path: Path):
    import cv2

    cap = cv2.VideoCapture(str(path))
    while True:
        ok, bgr = cap.read()
        if not ok:
            return
        yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def detect_clip(detector, video: Path) -> MotRows:
    """Run the ONNX detector on every frame (0-based frame numbers, as the Halmstad labels)."""
    f, b, s, c = [], [], [], []
    for i, image in enumerate(frames_of(video)):
        d = detector.detect(image)
        f.append(np.full(len(d), i))
        b.append(d.boxes_xyxy.astype(np.float64))
        s.append(d.scores.astype(np.float64))
        c.append(d.classes)
    n = sum(len(x) for x in f)
    return MotRows(np.concatenate(f).astype(np.int64), -np.ones(n, np.int64), np.concatenate(b).reshape(-1, 4),
                   np.concatenate(s), np.concatenate(c).astype(int))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--clips", type=int, default=0, help="first N single-target clips (0 = all)")
    ap.add_argument(
        "--clips-from",
        help="a YOLO split list (e.g. data/halmstad/IR_step5/test.txt): only the clips it names (held-out clips)",
    )
    ap.add_argument("--no-video", action="store_true", help="BoT-SORT without frames (no GMC)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--detections", help="folder of <clip>.txt MOT detection files (1-based frames)")
    ap.add_argument("--model", help="detector .onnx (uavloc.detect.Detector) run on every video frame")
    ap.add_argument(
        "--conf", type=float, default=0.1, help="detector score threshold with --model (keeps the low band)"
    )
    ap.add_argument("--long-track-frames", type=int, default=30)
    ap.add_argument("--json", help="write per-clip and pooled results here")
    args = ap.parse_args()
    root = Path(args.data)
    clips = single_target_clips(root)
    if args.clips_from:
        named = {
            Path(line.strip()).parent.name
            for line in Path(args.clips_from).read_text().splitlines()
            if line.strip()
        }
        clips = [c for c in clips if c in named]
    if args.clips:
        clips = clips[: args.clips]
    source = (
        f"MOT files in {args.detections}" if args.detections else f"degraded ground truth (seed {args.seed})"
    )
    detector = None
    if args.model:
        from uavloc.detect import Detector

        detector = Detector(args.model, conf_threshold=args.conf)
        source = f"{detector!r} on the video frames"
    print(f"machine: {machine()}\n{len(clips)} single-target clips, detections: {source}")
    per = {k: [] for k in ("bytetrack", "botsort")}
    pairs = {k: [] for k in per}
    times = {k: [] for k in per}
    for i, clip in enumerate(clips):
        gt = read_halmstad_labels(root / "labels" / f"{clip}_LABELS.csv")
        size = (320, 256) if clip.startswith("IR_") else (640, 512)
        if detector is not None:
            det = detect_clip(detector, root / "videos" / f"{clip}.mp4")
        elif args.detections:
            d = read_mot(Path(args.detections) / f"{clip}.txt")
            det = MotRows(d.frame - 1, d.ids, d.boxes, d.scores, d.classes)
        else:
            det = degrade(gt, size, seed=args.seed * 1000 + i)
        n_frames = int(max(gt.frame.max(), det.frame.max() if len(det) else 0)) + 1
        for kind in per:
            video = root / "videos" / f"{clip}.mp4"
            images = frames_of(video) if kind == "botsort" and not args.no_video and video.is_file() else None
            t0 = time.perf_counter()
            tr = track_sequence(make_tracker(kind), det, frames=range(n_frames), images=images)
            times[kind].append((time.perf_counter() - t0) / n_frames)
            per[kind].append(single_target_metrics(tr.frame, tr.ids, det.frame, args.long_track_frames))
            pairs[kind].append((gt.as_mot6(), tr.as_mot6()))
    rows, extra, out = [], [], {}
    for kind, label in (("botsort", "BoT-SORT"), ("bytetrack", "ByteTrack")):
        p = pool_single_target(per[kind])
        m = mot_metrics_many(pairs[kind])
        rows.append([label, p["NOT"], p["TL"], round(p["ATL"], 2), round(p["MR"], 2), round(p["LTMR"], 2)])
        extra.append([label, round(m["mota"], 4), round(m["idf1"], 4), round(m.get("HOTA", float("nan")), 4),
                      int(m["num_switches"]), round(p["mean_TL"], 1), round(1e3 * float(np.mean(times[kind])), 3)])  # fmt: skip
        out[kind] = {"pooled": p, "mot": m, "clips": {c: r.row() for c, r in zip(clips, per[kind])}}
    print_table(
        "Table 2 layout: object tracking metrics", ["Tracker", "NOT", "TL", "ATL", "MR (%)", "LTMR (%)"], rows
    )
    print_table("Standard MOT metrics (pooled) and speed",
                ["Tracker", "MOTA", "IDF1", "HOTA", "ID sw.", "mean TL/clip", "ms/frame (incl. GMC)"], extra)  # fmt: skip
    print("\npaper Table 2 (its own test videos and YOLO11 detections): BoT-SORT 45 262 79.91 87.79 67.92; "
          "ByteTrack 51 276 72.37 96.64 68.48")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
