"""Error-state EKF on the real EuRoC V1_02 IMU (40 s, 200 Hz) with visual updates simulated from the
ground truth, against IMU-only dead reckoning over the same span (issue 9, "Real IMU").

    python benchmarks/ekf_euroc.py [--plots logs/bench/ekf_euroc]

Updates: 30 Hz, noise 5 cm / 1 deg, 50 ms capture-to-arrival latency (applied by rollback and
replay), 10 % random dropouts, variants with gross outliers, position-only updates and 150 ms
latency. The filter starts at the first ground-truth state with zero biases (they are estimated);
dead reckoning starts from the same state, once with zero and once with the ground-truth biases.
Goal of the issue: position RMSE within 2x the update noise (0.10 m), attitude within 2 deg.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.imu import read_euroc_groundtruth, read_euroc_imu  # noqa: E402
from uavloc.imu.synthetic import Trajectory  # noqa: E402
from uavloc.navigation.eskf import EkfNoise, ErrorStateEKF  # noqa: E402
from uavloc.navigation.evaluation import (  # noqa: E402
    SimulatedUpdates,
    dead_reckoning,
    run_fusion,
    simulate_pose_updates,
    trajectory_errors,
)

DATA = ROOT.parent / "shared" / "data" / "euroc_v102" / "mav0"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--inflation", type=float, default=5.0, help="IMU noise inflation of the EKF")
    ap.add_argument("--plots", help="folder for the error plots (needs matplotlib)")
    args = ap.parse_args()
    gt = read_euroc_groundtruth(args.data)
    t0 = int(gt.t_ns[0])
    imu = read_euroc_imu(args.data).slice_time(t0, gt.t_ns[-1] + 1)
    t = imu.seconds(t0)
    truth = Trajectory.from_groundtruth(gt, t0)
    print(f"machine: {machine()}")
    print(f"EuRoC V1_02: {len(imu)} IMU samples over {t[-1]:.1f} s; ground truth {len(gt)} poses at 40 Hz")

    base = SimulatedUpdates(rate_hz=30, sigma_p_m=0.05, sigma_theta_deg=1.0, latency_s=0.05, dropout=0.1)
    scenarios = {
        "nominal (50 ms latency, 10% dropout)": base,
        "+ 3% outliers of 1 m": replace(base, outlier_rate=0.03),
        "+ 30% position-only": replace(base, position_only_rate=0.3),
        "150 ms latency, 30% dropout": replace(base, latency_s=0.15, dropout=0.3),
        "no latency, no dropout": replace(base, latency_s=0.0, dropout=0.0),
    }
    rows, runs = [], {}
    for name, sim in scenarios.items():
        ekf = ErrorStateEKF(EkfNoise(inflation=args.inflation), gate_probability=0.999)
        ekf.initialize(0.0, gt.p[0], gt.v[0], gt.q[0], 0.05, 0.05, np.radians(1.0), 0.2, np.radians(1.0))
        meas = simulate_pose_updates(truth, sim)
        start = time.perf_counter()
        run = run_fusion(imu, t, ekf, meas)
        wall = time.perf_counter() - start
        e = trajectory_errors(t, run.p, run.q, truth, run.P_pose)
        res = [m.result for m in run.measurements if m.result is not None]
        acc = np.mean([r.accepted for r in res])
        rows.append([name, len(res), f"{acc:.3f}", e["position_rmse_m"], *[f"{v:.3f}" for v in e["position_rmse_axis_m"]],
                     e["attitude_rmse_deg"], e["max_position_error_m"], e["mean_nees_6dof"], e["mean_nees_position"],
                     run.spd_repairs, f"{run.min_eig:.1e}", f"{t[-1] / wall:.1f}x"])  # fmt: skip
        runs[name] = (run, e)
    print_table(
        f"EKF + simulated visual updates (IMU noise inflation {args.inflation}); NEES: 6 / 3 = consistent",
        ["scenario", "updates", "accepted", "pos RMSE m", "x", "y", "z", "att RMSE deg", "max pos err m",
         "NEES 6dof", "NEES pos", "SPD repairs", "min eig P", "speed"],
        rows,
    )  # fmt: skip

    dr_rows = []
    for label, ba, bg in (("zero biases", None, None), ("ground-truth biases", gt.ba[0], gt.bg[0])):
        p, q = dead_reckoning(imu, t, gt.p[0], gt.v[0], gt.q[0], ba, bg)
        e = trajectory_errors(t, p, q, truth)
        err = np.linalg.norm(e["position_error"], axis=1)
        at = [err[np.searchsorted(t, s)] for s in (1, 5, 10, 20)] + [err[-1]]
        dr_rows.append([f"IMU only, {label}", *at, e["position_rmse_m"], e["attitude_rmse_deg"]])
    e = runs["nominal (50 ms latency, 10% dropout)"][1]
    err = np.linalg.norm(e["position_error"], axis=1)
    dr_rows.append(["EKF nominal", *[err[np.searchsorted(t, s)] for s in (1, 5, 10, 20)], err[-1], e["position_rmse_m"],
                    e["attitude_rmse_deg"]])  # fmt: skip
    print_table("Drift: position error (m) after 1/5/10/20 s and at the end (39 s)",
                ["run", "1 s", "5 s", "10 s", "20 s", "end", "pos RMSE m", "att RMSE deg"], dr_rows)  # fmt: skip

    sweep = []
    for infl in (1.0, 2.0, 5.0, 10.0):
        ekf = ErrorStateEKF(EkfNoise(inflation=infl))
        ekf.initialize(0.0, gt.p[0], gt.v[0], gt.q[0], 0.05, 0.05, np.radians(1.0), 0.2, np.radians(1.0))
        run = run_fusion(imu, t, ekf, simulate_pose_updates(truth, base))
        e = trajectory_errors(t, run.p, run.q, truth, run.P_pose)
        sweep.append(
            [infl, e["position_rmse_m"], e["attitude_rmse_deg"], e["mean_nees_6dof"], e["mean_nees_position"]]
        )
    print_table("IMU noise inflation (datasheet densities x factor), nominal updates",
                ["inflation", "pos RMSE m", "att RMSE deg", "NEES 6dof", "NEES pos"], sweep)  # fmt: skip
    run = runs["nominal (50 ms latency, 10% dropout)"][0]
    print(f"estimated biases at the end: ba {np.round(run.ba[-1], 3)} (gt {np.round(gt.ba[0], 3)}), "
          f"bg {np.round(run.bg[-1], 4)} (gt {np.round(gt.bg[0], 4)})")  # fmt: skip

    ekf = ErrorStateEKF(EkfNoise())
    ekf.initialize(0.0, gt.p[0], gt.v[0], gt.q[0])
    n = 5000
    start = time.perf_counter()
    for i in range(n):
        ekf.predict(imu.gyro[i % len(imu)], imu.accel[i % len(imu)], 0.005)
    rate = n / (time.perf_counter() - start)
    print(f"\nEKF prediction: {rate:.0f} steps/s ({rate / 200:.0f}x the 200 Hz IMU), one core, numpy")
    if args.plots:
        _plots(Path(args.plots), t, runs["nominal (50 ms latency, 10% dropout)"][1], truth, imu, gt)


def _plots(out: Path, t, e, truth, imu, gt) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots")
        return
    out.mkdir(parents=True, exist_ok=True)
    p_dr, _ = dead_reckoning(imu, t, gt.p[0], gt.v[0], gt.q[0], gt.ba[0], gt.bg[0])
    gt_p = truth.resample(t).p
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for i, name in enumerate("xyz"):
        axes[i].plot(t, e["position_error"][:, i], label="EKF")
        axes[i].set_ylabel(f"err {name} [m]")
    axes[3].semilogy(t, np.linalg.norm(e["position_error"], axis=1), label="EKF")
    axes[3].semilogy(t, np.linalg.norm(p_dr - gt_p, axis=1), label="IMU only (gt biases)")
    axes[3].set_ylabel("|err| [m]"), axes[3].set_xlabel("t [s]"), axes[3].legend()
    fig.tight_layout()
    fig.savefig(out / "euroc_errors.png", dpi=110)
    print(f"plot: {out / 'euroc_errors.png'}")


if __name__ == "__main__":
    main()
