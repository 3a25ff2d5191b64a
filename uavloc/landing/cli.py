"""``uavloc landing`` (alias ``uavloc land``): camera and aircraft pose per frame from an exported LandNet.

    uavloc landing --model landnet.onnx --calib calibration.json VIDEO_OR_IMAGES_OR_FOLDERS... [--out poses.csv]
                   [--truth poses.csv]

Prints one line per frame: camera and aircraft WGS84 position (deg, deg, m) and yaw/pitch/roll (deg,
w.r.t. the local NED); ``--out`` writes the aircraft poses in the landing ``poses.csv`` columns,
``--truth`` (a landing poses.csv of the same frames) prints the Table 3-4 RMSEs. Frames are read
a batch at a time (``uavloc.detect.video.iter_frames``), so an approach of any length fits in memory.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

import numpy as np

from uavloc.detect.video import iter_frames
from uavloc.errors import DataError, InputError
from uavloc.io_atomic import atomic_text_file

T = TypeVar("T")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "landing", aliases=["land"], help="aircraft pose on approach from a LandNet model (papers/004)"
    )
    p.add_argument("--model", required=True, help="landnet/posenet .onnx from `python -m export`")
    p.add_argument("--calib", required=True, help="calibration.json (intrinsics + camera_to_body mount)")
    p.add_argument("images", nargs="+", help="one video, or image files / folders of images (sorted by name)")
    p.add_argument("--out", help="write aircraft poses as CSV (name,lat,lon,alt,roll,pitch,yaw,height_ft)")
    p.add_argument(
        "--truth", help="landing poses.csv of the same frames: print RMSE overall and per height band"
    )
    p.add_argument("--batch-size", type=int, default=8, help="frames per model call (and read at a time)")
    p.add_argument("--quiet", action="store_true", help="no per-frame lines")
    p.set_defaults(func=run_landing)


def chunks(items: Iterable[T], size: int) -> Iterator[list[T]]:
    """Consecutive lists of ``size`` items (the last may be shorter), drawn lazily."""
    it = iter(items)
    while chunk := list(itertools.islice(it, size)):
        yield chunk


def read_truth(path: str) -> dict[str, np.ndarray]:
    """The pose columns of a landing poses.csv (checked before any frame is run)."""
    fields = ("lat", "lon", "alt", "roll", "pitch", "yaw")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or any(k not in rows[0] for k in fields):
        raise DataError(f"{path}: a landing poses.csv needs columns {','.join(fields)}")
    try:
        truth = {k: np.array([float(r[k]) for r in rows]) for k in (*fields, "height_ft") if k in rows[0]}
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: non-numeric or missing value ({exc})") from None
    bad = ~np.all(np.isfinite(np.column_stack(list(truth.values()))), axis=1)
    if np.any(bad):
        raise DataError(f"{path}: line {int(np.argmax(bad)) + 2} has a NaN/inf pose; fix or drop that frame")
    return truth


def run_landing(args: argparse.Namespace) -> int:
    from uavloc.landing.estimator import LandingEstimator

    est = LandingEstimator(args.model, args.calib, batch_size=args.batch_size)
    truth = read_truth(args.truth) if args.truth else None
    names: list[str] = []
    T_rb: list[np.ndarray] = []
    with contextlib.ExitStack() as stack:
        csv_out = stack.enter_context(atomic_text_file(args.out)) if args.out else None
        if csv_out:
            csv_out.write("name,lat,lon,alt,roll,pitch,yaw,height_ft\n")
        if not args.quiet:
            print(
                "name cam_lat cam_lon cam_alt cam_yaw cam_pitch cam_roll | ac_lat ac_lon ac_alt ac_yaw ac_pitch ac_roll"
            )
        for batch in chunks(iter_frames(args.images), est.batch_size):
            part = est.estimate([image for _, _, image in batch])
            c, a = part.camera, part.aircraft
            for i, (_, name, _) in enumerate(batch):
                if not args.quiet:
                    print(
                        f"{name} {c.lat_deg[i]:.7f} {c.lon_deg[i]:.7f} {c.alt_m[i]:.2f} {c.yaw_deg[i]:.3f} "
                        f"{c.pitch_deg[i]:.3f} {c.roll_deg[i]:.3f} | {a.lat_deg[i]:.7f} {a.lon_deg[i]:.7f} "
                        f"{a.alt_m[i]:.2f} {a.yaw_deg[i]:.3f} {a.pitch_deg[i]:.3f} {a.roll_deg[i]:.3f}"
                    )
                if csv_out:
                    csv_out.write(
                        f"{name},{a.lat_deg[i]:.10f},{a.lon_deg[i]:.10f},{a.alt_m[i]:.4f},{a.roll_deg[i]:.6f},"
                        f"{a.pitch_deg[i]:.6f},{a.yaw_deg[i]:.6f},{a.height_ft[i]:.3f}\n"
                    )
            names += [name for _, name, _ in batch]
            T_rb.append(part.T_rb)
    if args.out:
        print(f"{len(names)} aircraft poses -> {args.out}")
    if truth is not None:
        from uavloc.landing.metrics import band_rmse, body_errors, table4_markdown
        from uavloc.landing.pose import from_wgs84

        if len(truth["lat"]) != len(names):
            raise InputError(
                f"{args.truth}: {len(truth['lat'])} rows for {len(names)} frames; give the poses of exactly these frames"
            )
        T_gt = from_wgs84(est.runway, *(truth[k] for k in ("lat", "lon", "alt", "yaw", "pitch", "roll")))
        height = truth.get("height_ft", T_gt[:, 2, 3] / 0.3048)
        print(
            table4_markdown(
                {Path(args.model).stem: band_rmse(body_errors(np.concatenate(T_rb), T_gt), height)}
            ),
            end="",
        )
    return 0
