"""How good the two kinds of visual update are, frame by frame, on the rendered indoor room.

    python benchmarks/navigation_pnp_consistency.py [--cache data/nav_indoor/cache/gt.pkl] [--maskrcnn m.onnx]

The testing flight of ``navigation_indoor.py`` (same room, IMU and map; oracle descriptors, so every
match is right and only the geometry is measured) is run twice: with PnP pose updates from >= 4
matched segments (``use_pnp=True``, the default) and with the centroid (3D-3D landmark) update
only. For every update: the body position it implies against the ground truth at its capture time,
by the number of matches, and for the PnP poses the normalised estimation error squared against the
covariance the filter is given (a chi-square of 3 dof if the covariance is right: median 2.37).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import navigation_indoor as ni  # noqa: E402

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.navigation.config import NavigationConfig  # noqa: E402
from uavloc.navigation.evaluation import trajectory_errors  # noqa: E402
from uavloc.navigation.fusion import PoseMeasurement  # noqa: E402
from uavloc.navigation.maps import build_global_map  # noqa: E402
from uavloc.navigation.pipeline import Navigator, run_navigation  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402


def _rotation_error(R_true: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Small-angle rotation vector of R_true^T R (rad)."""
    d = R_true.T @ R
    return 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ni.add_room_args(ap)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, testing, camera, _ = ni.room_segments(args)
    imu, truth, T_wb = ni.flight_imu([f.t for f in testing], np.stack([f.T_wc for f in testing]))
    truth_at = {round(f.t, 6): T for f, T in zip(testing, T_wb)}
    t_imu = imu.seconds()
    for f in testing:
        f.T_wc = None  # the navigator must not see the poses
    ni.describe(mapping, "oracle")
    ni.describe(testing, "oracle")
    gmap = build_global_map(mapping)
    rows, by_count = [], []
    for name, use_pnp in (("PnP from >= 4 matches", True), ("centroids only", False)):
        nav = Navigator(gmap, camera, T_BC_FORWARD, NavigationConfig(use_pnp=use_pnp), None)
        nav.initialize(0.0, truth.p[0], truth.v[0], truth.q[0])
        applied: list = []
        add = nav.fusion.add_measurement
        nav.fusion.add_measurement = lambda m, add=add, log=applied: log.append(m) or add(m)
        res = run_navigation(nav, imu, t_imu, testing)
        e = trajectory_errors(t_imu, res.p, res.q, truth)
        upd = [r for r in res.diagnostics if r["kind"] in ("pose", "landmarks")]
        err = np.array([np.linalg.norm([r["p_meas_x"], r["p_meas_y"], r["p_meas_z"]] - truth_at[round(r["t"], 6)][:3, 3])
                        for r in upd])  # fmt: skip
        n = np.array([r["n_matches"] for r in upd])
        nees_p, nees_r = [], []
        for m in applied:
            if isinstance(m, PoseMeasurement):
                T = truth_at[round(m.t, 6)]
                d, w = m.p - T[:3, 3], _rotation_error(T[:3, :3], m.R_wb)
                nees_p.append(d @ np.linalg.solve(m.cov[:3, :3], d))
                nees_r.append(w @ np.linalg.solve(m.cov[3:, 3:], w))
        nees = f"{np.median(nees_p):.2f} / {np.median(nees_r):.2f}" if nees_p else "-"
        rows.append([name, len(upd), f"{np.median(err):.3f}", f"{np.percentile(err, 90):.3f}", nees,
                     f"{e['position_rmse_m']:.3f}", f"{e['attitude_rmse_deg']:.3f}"])  # fmt: skip
        by_count.append([name] + [f"{np.median(err[n == k]):.3f} ({(n == k).sum()})" if (n == k).any() else "-"
                                  for k in (4, 5, 6, 8, 10)])  # fmt: skip
    masks = "Mask R-CNN" if args.maskrcnn else "ground-truth"
    print_table(
        f"Visual updates on the rendered room's testing flight, {masks} masks, oracle descriptors",
        ["updates", "n", "implied position error median m", "p90 m", "PnP NEES median pos / att (2.37 if right)",
         "trajectory RMSE m", "attitude RMSE deg"],
        rows,
    )  # fmt: skip
    print_table(
        "Implied position error median m (updates) by matched segments",
        ["updates", "4", "5", "6", "8", "10"],
        by_count,
    )


if __name__ == "__main__":
    main()
