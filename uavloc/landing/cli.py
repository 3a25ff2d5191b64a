"""``uavloc landing`` (alias ``uavloc land``): camera and aircraft pose per frame from an exported LandNet.

    uavloc landing --model landnet.onnx --calib calibration.json IMAGES_OR_FOLDERS... [--out poses.csv]
                   [--truth poses.csv]

Prints one line per frame: camera and aircraft WGS84 position (deg, deg, m) and yaw/pitch/roll (deg,
w.r.t. the local NED); ``--out`` writes the aircraft poses in the landing ``poses.csv`` columns,
``--truth`` (a landing poses.csv of the same frames) prints the Table 3-4 RMSEs.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import cv2
import numpy as np

from uavloc.errors import DataError, InputError
from uavloc.io_atomic import atomic_text_file

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "landing", aliases=["land"], help="aircraft pose on approach from a LandNet model (papers/004)"
    )
    p.add_argument("--model", required=True, help="landnet/posenet .onnx from `python -m export`")
    p.add_argument("--calib", required=True, help="calibration.json (intrinsics + camera_to_body mount)")
    p.add_argument("images", nargs="+", help="image files or folders of images (sorted by name)")
    p.add_argument("--out", help="write aircraft poses as CSV (name,lat,lon,alt,roll,pitch,yaw,height_ft)")
    p.add_argument(
        "--truth", help="landing poses.csv of the same frames: print RMSE overall and per height band"
    )
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--quiet", action="store_true", help="no per-frame lines")
    p.set_defaults(func=run_landing)


def image_paths(items: list[str]) -> list[Path]:
    out: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            out += sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        elif path.is_file():
            out.append(path)
        else:
            raise DataError(f"{path}: no such image or folder")
    if not out:
        raise DataError(f"{' '.join(items)}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return out


def read_rgb(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataError(f"{path}: unreadable image (corrupt or not an image)")
    return np.ascontiguousarray(bgr[..., ::-1])


def read_truth(path: str, n: int) -> dict[str, np.ndarray]:
    fields = ("lat", "lon", "alt", "roll", "pitch", "yaw")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or any(k not in rows[0] for k in fields):
        raise DataError(f"{path}: a landing poses.csv needs columns {','.join(fields)}")
    if len(rows) != n:
        raise InputError(f"{path}: {len(rows)} rows for {n} images; give the poses of exactly these frames")
    try:
        return {k: np.array([float(r[k]) for r in rows]) for k in (*fields, "height_ft") if k in rows[0]}
    except ValueError as exc:
        raise DataError(f"{path}: non-numeric value ({exc})") from None


def run_landing(args: argparse.Namespace) -> int:
    from uavloc.landing.estimator import LandingEstimator

    est = LandingEstimator(args.model, args.calib, batch_size=args.batch_size)
    paths = image_paths(args.images)
    result = est.estimate([read_rgb(p) for p in paths])
    c, a = result.camera, result.aircraft
    if not args.quiet:
        print(
            "name cam_lat cam_lon cam_alt cam_yaw cam_pitch cam_roll | ac_lat ac_lon ac_alt ac_yaw ac_pitch ac_roll"
        )
        for i, p in enumerate(paths):
            print(
                f"{p.name} {c.lat_deg[i]:.7f} {c.lon_deg[i]:.7f} {c.alt_m[i]:.2f} {c.yaw_deg[i]:.3f} {c.pitch_deg[i]:.3f} "
                f"{c.roll_deg[i]:.3f} | {a.lat_deg[i]:.7f} {a.lon_deg[i]:.7f} {a.alt_m[i]:.2f} {a.yaw_deg[i]:.3f} "
                f"{a.pitch_deg[i]:.3f} {a.roll_deg[i]:.3f}"
            )
    if args.out:
        with atomic_text_file(args.out) as fh:
            fh.write("name,lat,lon,alt,roll,pitch,yaw,height_ft\n")
            for i, p in enumerate(paths):
                fh.write(
                    f"{p.name},{a.lat_deg[i]:.10f},{a.lon_deg[i]:.10f},{a.alt_m[i]:.4f},{a.roll_deg[i]:.6f},"
                    f"{a.pitch_deg[i]:.6f},{a.yaw_deg[i]:.6f},{a.height_ft[i]:.3f}\n"
                )
        print(f"{len(paths)} aircraft poses -> {args.out}")
    if args.truth:
        from uavloc.landing.metrics import band_rmse, body_errors, table4_markdown
        from uavloc.landing.pose import from_wgs84

        t = read_truth(args.truth, len(paths))
        T_gt = from_wgs84(est.runway, t["lat"], t["lon"], t["alt"], t["yaw"], t["pitch"], t["roll"])
        height = t.get("height_ft", T_gt[:, 2, 3] / 0.3048)
        print(
            table4_markdown({Path(args.model).stem: band_rmse(body_errors(result.T_rb, T_gt), height)}),
            end="",
        )
    return 0
