"""Stereo localisation and PTZ tracking in the simulated 8 m x 4 m arena (papers/001 Tables 3-5 layout).

    python benchmarks/triangulation_arena.py [--duration-s 40] [--views 14] [--tracker botsort]

1. Calibration, as the paper: each fixed camera's intrinsics from rendered close-range checkerboard
   views (outlier views dropped to a mean error <= 1 px), then the stereo extrinsics with the
   intrinsics fixed from large-board views both cameras see; the rig is anchored in the world by one
   board at a surveyed pose (the paper aligns to its motion-capture frame).
2. Flights: fixed elliptical paths at 0.3/0.5/1.0 m/s and random waypoint paths (0.3-1 m/s legs),
   15 fps, detector noise (1 px box jitter, 5% misses per camera, false positives).
3. The asynchronous pipeline (detect -> track -> midpoint triangulation with the distance gate ->
   PTZ command) runs on the *estimated* cameras; the PTZ simulator (50 ms command latency, slew and
   zoom limits) scores the success rate. DLT (cv2.triangulatePoints) on the same tracked centres is
   reported for comparison.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.ptz import PTZCameraSim, success_rate  # noqa: E402
from uavloc.ptz.arena import Arena, ArenaConfig, ArenaDetector, drone_corners  # noqa: E402
from uavloc.stereo import (  # noqa: E402
    CalibratedCamera,
    Checkerboard,
    calibrate_intrinsics,
    calibrate_stereo,
    error_3d,
    find_corners,
    render_checkerboard,
    triangulate_dlt,
)
from uavloc.stereo.checkerboard import board_pose  # noqa: E402
from uavloc.tracking import make_tracker  # noqa: E402
from uavloc.tracking.pipeline import PipelineConfig, StereoTrackingPipeline  # noqa: E402


def _oriented(pts, T_cb, cam, board):
    """OpenCV may list corners from either end; keep the order of ``board.object_points``."""
    if pts is None:
        return None
    truth, _ = cv2.projectPoints(
        board.object_points(), cv2.Rodrigues(T_cb[:3, :3])[0], T_cb[:3, 3], cam.K, np.array(cam.dist)
    )
    truth = truth.reshape(-1, 2)
    return pts if np.abs(pts - truth).max() <= np.abs(pts[::-1] - truth).max() else pts[::-1].copy()


def calibrate_rig(arena: Arena, views: int, seed: int):
    rng = np.random.default_rng(seed)
    small = Checkerboard(9, 6, 0.04)
    est_intr, intr_rows = [], []
    for j, cam in enumerate(arena.cameras):
        pts = []
        for i in range(views):
            T = board_pose(
                small,
                rng.uniform(0.6, 1.0),
                rng.uniform(-0.5, 0.5, 3) * [1, 1, 0.3],
                rng.uniform(-0.1, 0.1, 2),
            )
            pts.append(
                find_corners(
                    render_checkerboard(cam.camera, T, small, supersample=1, seed=100 * j + i), small
                )
            )
        res = calibrate_intrinsics(pts, small, (cam.camera.width, cam.camera.height))
        est_intr.append(res.camera)
        intr_rows.append([cam.name, len(res.kept), len(res.dropped), round(res.mean_error, 3),
                          round(res.camera.fx - cam.camera.fx, 2), round(res.camera.cx - cam.camera.cx, 2)])  # fmt: skip
    # extrinsics: an A1-like board (0.1 m squares) held upright at several places in the arena
    big = Checkerboard(8, 5, 0.1)
    p1, p2, poses = [], [], []
    for i in range(max(8, views)):
        c = np.array([rng.uniform(3.0, 5.0), rng.uniform(1.0, 2.5), rng.uniform(0.9, 1.5)])
        yaw = rng.uniform(-0.2, 0.2)
        # upright board: its x along world x, its y pointing down (world -z), normal along world +y
        R_wb = cv2.Rodrigues(np.array([0.0, 0.0, yaw]))[0] @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0.0]])
        T_wb = np.eye(4)
        T_wb[:3, :3] = R_wb
        T_wb[:3, 3] = c - R_wb @ big.centre
        poses.append(T_wb)
        for j, pl in enumerate((p1, p2)):
            cam = arena.cameras[j]
            T_cb = cam.T_cw @ T_wb
            img = render_checkerboard(cam.camera, T_cb, big, supersample=1, seed=1000 + 10 * i + j)
            pl.append(_oriented(find_corners(img, big), T_cb, cam.camera, big))
    st = calibrate_stereo(p1, p2, est_intr[0], est_intr[1], big)
    # anchor: the first board pose both cameras saw is surveyed in the world
    k = int(st.kept[0])
    ok, rvec, tvec = cv2.solvePnP(big.object_points(), p1[k], est_intr[0].K, np.array(est_intr[0].dist))
    T_c1b = np.eye(4)
    T_c1b[:3, :3], T_c1b[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    T_c1w = T_c1b @ np.linalg.inv(poses[k])
    cams = [
        CalibratedCamera(est_intr[0], T_c1w, "cam1"),
        CalibratedCamera(est_intr[1], st.T_21 @ T_c1w, "cam2"),
    ]
    centre_err = [1e3 * np.linalg.norm(e.centre - t.centre) for e, t in zip(cams, arena.cameras)]
    return cams, intr_rows, st, centre_err


def fly(arena: Arena, cams, tracker: str, uf: float):
    sim = PTZCameraSim(arena.mount)
    dets = [ArenaDetector(arena, j, seed=arena.cfg.seed) for j in range(2)]
    pipe = StereoTrackingPipeline(dets, cams, [make_tracker(tracker), make_tracker(tracker)], arena.mount,
                                  config=PipelineConfig(undershoot=uf))  # fmt: skip
    res = pipe.run((t, [k, k]) for k, t in enumerate(arena.times))
    hit = [r for r in res if len(r.points)]
    idx = np.array([r.index for r in hit], int)
    e = error_3d(np.array([r.points[0] for r in hit]), arena.positions[idx]) if hit else None
    # DLT on the same tracked centres (frames where both cameras have exactly one track)
    uv1, uv2, di = [], [], []
    for r in res:
        if len(r.tracks[0]) == 1 and len(r.tracks[1]) == 1:
            uv1.append(0.5 * (r.tracks[0].boxes[0, :2] + r.tracks[0].boxes[0, 2:]) - 0.5)
            uv2.append(0.5 * (r.tracks[1].boxes[0, :2] + r.tracks[1].boxes[0, 2:]) - 0.5)
            di.append(r.index)
    e_dlt = (
        error_3d(triangulate_dlt(cams[0], cams[1], np.array(uv1), np.array(uv2)), arena.positions[di])
        if di
        else None
    )
    seen, frac = [], []
    for r in res:
        if r.command is not None and "e2e_ms" in r.latency_ms:  # sent (not superseded)
            sim.command(r.command, r.timestamp_s + r.latency_ms["e2e_ms"] / 1e3)
        sim.advance(r.timestamp_s)
        corners = drone_corners(arena.positions[r.index])[0]
        seen.append(sim.sees(corners))
        if seen[-1]:
            frac.append(sim.target_fraction(corners))
    e2e = [r.latency_ms["e2e_ms"] for r in res if "e2e_ms" in r.latency_ms]
    return {
        "speed": float(np.mean(np.linalg.norm(np.diff(arena.positions, axis=0), axis=1)) * arena.cfg.fps),
        "e": e, "e_dlt": e_dlt, "recall": 100.0 * len(hit) / len(res), "success": success_rate(seen),
        "e2e": float(np.median(e2e)) if e2e else float("nan"),
        "track": float(np.median([r.latency_ms["track_ms"] for r in res])),
        "frac": float(np.median(frac)) if frac else float("nan"),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--views", type=int, default=14)
    ap.add_argument("--tracker", default="botsort")
    ap.add_argument("--undershoot", type=float, default=0.4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    t0 = time.perf_counter()
    base = Arena(ArenaConfig(seed=args.seed))
    cams, intr_rows, st, centre_err = calibrate_rig(base, args.views, args.seed)
    print_table("Calibration (rendered checkerboards; cf. paper Table 3)",
                ["camera", "views kept", "dropped", "mean error (px)", "fx error (px)", "cx error (px)"], intr_rows)  # fmt: skip
    print(f"stereo: {len(st.kept)} pairs, mean error {st.mean_error:.3f} px, rms {st.rms:.3f}; "
          f"camera centre errors {centre_err[0]:.1f} / {centre_err[1]:.1f} mm  ({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    rows, cmp_rows = [], []
    runs = [("Fixed 0.3 m/s", "fixed", 0.3), ("Fixed 0.5 m/s", "fixed", 0.5), ("Fixed 1.0 m/s", "fixed", 1.0),
            ("Random A", "random", 0), ("Random B", "random", 0)]  # fmt: skip
    for k, (name, path, v) in enumerate(runs):
        arena = Arena(
            ArenaConfig(path=path, speed_m_s=v or 0.5, duration_s=args.duration_s, seed=args.seed + k)
        )
        r = fly(arena, cams, args.tracker, args.undershoot)
        e = r["e"]
        if e is None:
            rows.append([name, "-", "no triangulated frame"] + ["-"] * 7)
            continue
        rows.append([name, round(1e3 * r["speed"]), round(1e3 * np.median(e["x"]), 1), round(1e3 * np.median(e["y"]), 1),
                     round(1e3 * np.median(e["z"]), 1), round(1e3 * np.median(e["norm"]), 1), round(r["recall"], 2),
                     round(r["success"], 2), round(r["e2e"], 2), round(r["frac"], 3)])  # fmt: skip
        cmp_rows.append(
            [name, round(1e3 * np.median(e["norm"]), 2), round(1e3 * np.median(r["e_dlt"]["norm"]), 2)]
        )
    print_table(f"Arena flights, {args.tracker}, UF {args.undershoot} (cf. paper Tables 4-5)",
                ["experiment", "mean speed (mm/s)", "median X (mm)", "median Y (mm)", "median Z (mm)", "median 3D (mm)",
                 "recall (%)", "PTZ success (%)", "median E2E (ms)", "target width / PTZ frame"], rows)  # fmt: skip
    print_table(
        "Midpoint vs DLT on the same tracked centres (median 3D error, mm)",
        ["experiment", "midpoint", "DLT"],
        cmp_rows,
    )
    print("\npaper: median X/Y/Z 10-30 / 24-42 / 28-44 mm, recall 66.8-77.7%, PTZ success 92.58% at 15 fps, E2E 64.23 ms "
          "(its E2E is dominated by the IP camera delay; here E2E is pipeline compute, the 50 ms PTZ latency is simulated)")  # fmt: skip


if __name__ == "__main__":
    main()
