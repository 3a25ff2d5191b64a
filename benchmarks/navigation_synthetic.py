"""The whole segment loop (matching + PnP/centroid updates + EKF on a synthetic 200 Hz IMU) on the
synthetic segment arena, per descriptor and centroid mode (issue 9, "Synthetic flights").

    python benchmarks/navigation_synthetic.py [--model logs/export/demo/demo.onnx] [--duration 20]

Scene: 24 boxes/cylinders (7 labels) on a ring, a mapping orbit with true poses builds the global
map; the query flight is a 20 s figure eight (ADIS16448 noise, 200 Hz) with a forward RGB-D camera
at 30 Hz. Descriptors: "oracle" (per-object code + noise: matching limited only by geometry),
"eigen" (SegMatch's 7 eigenvalue features), "segmap" (the exported SegMap CNN, if --model).
Centroid modes: "nn" (matched local segment fitted to its map segment's points) and "none" (raw
map centroids against the mask centre: the thesis's method, biased by partial views).
Match precision = correct / matched; recall = correct / observed segments; PnP success = pose
updates / frames with >= 4 matches. Frames carry no segmenter cost (segments come from geometry).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.evaluation import dead_reckoning, trajectory_errors  # noqa: E402
from uavloc.navigation.pipeline import Navigator, run_navigation  # noqa: E402
from uavloc.navigation.synthetic_scene import make_synthetic_flight  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="segmap .onnx for the 'segmap' descriptor rows")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plots", help="folder for Fig. 3.20-3.23 style plots of the first run (matplotlib)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    descriptors: dict[str, object] = {"oracle": "oracle", "eigen": "eigen"}
    if args.model:
        from uavloc.segments.descriptor import SegmentDescriber

        descriptors["segmap"] = SegmentDescriber(args.model).describe
    rows = []
    first = True
    for name, kind in descriptors.items():
        start = time.perf_counter()
        flight = make_synthetic_flight(args.duration, descriptor=kind, seed=args.seed)
        describe_s = time.perf_counter() - start
        tr = flight.truth
        n_obs = sum(len(f) for f in flight.frames)
        for mode in ("nn", "none"):
            if mode == "nn":
                cfg = NavigationConfig()
            else:  # the thesis: raw centroids + mask centres; noise widened for their ~0.3 m bias (tight
                # sigmas make the gate reject most updates and the filter diverge: see docs/navigation.md)
                cfg = NavigationConfig(centroid_refinement="none", pnp_image_point="mask_centre", pose_sigma_floor_m=0.25,
                                       pose_sigma_floor_deg=3.0, landmark_sigma_m=0.3)  # fmt: skip
            nav = Navigator(flight.global_map, flight.camera, flight.T_bc, cfg)
            nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
            res = run_navigation(nav, flight.imu, flight.t_imu, flight.frames)
            e = trajectory_errors(flight.t_imu, res.p, res.q, tr)
            d = res.diagnostics
            n_match = sum(r["n_matches"] for r in d)
            n_corr = sum(r["n_correct"] for r in d)
            ge4 = [r for r in d if r["n_matches"] >= 4]
            pnp_ok = np.mean([r["kind"] == "pose" for r in ge4]) if ge4 else float("nan")
            fps = len(d) / res.stats["wall_s"]
            rows.append([name, mode, len(flight.global_map), f"{n_corr / max(n_match, 1):.3f}", f"{n_corr / max(n_obs, 1):.3f}",
                         f"{pnp_ok:.3f}", f"{np.mean([r['accepted'] for r in d]):.3f}", e["position_rmse_m"],
                         *[f"{v:.3f}" for v in e["position_rmse_axis_m"]], e["attitude_rmse_deg"], e["max_position_error_m"],
                         f"{fps:.0f}", f"{res.stats['realtime_factor']:.2f}x"])  # fmt: skip
            if first and args.plots:
                from uavloc.navigation.outputs import plot_run

                p_dr, _ = dead_reckoning(flight.imu, flight.t_imu, tr.p[0], tr.v[0], tr.q[0])
                files = plot_run(args.plots, res, tr.p, p_dr)
                print("plots:", ", ".join(str(f) for f in files))
                first = False
        print(
            f"[{name}] scene + descriptors: {describe_s:.1f} s for {len(flight.frames)} frames, {n_obs} segments"
        )
    p_dr, q_dr = dead_reckoning(flight.imu, flight.t_imu, tr.p[0], tr.v[0], tr.q[0])
    dr = trajectory_errors(flight.t_imu, p_dr, q_dr, tr)
    print_table(
        f"Synthetic arena, {args.duration:.0f} s figure eight, 30 Hz frames, 200 Hz IMU "
        f"(IMU only: RMSE {dr['position_rmse_m']:.2f} m, final {dr['final_position_error_m']:.2f} m)",
        ["descriptor", "centroids", "map segs", "match prec", "match recall", "PnP success", "accepted",
         "pos RMSE m", "x", "y", "z", "att RMSE deg", "max err m", "loop frames/s", "real time"],
        rows,
    )  # fmt: skip


if __name__ == "__main__":
    main()
