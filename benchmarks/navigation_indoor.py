"""The segment loop on rendered indoor flights (the Mask R-CNN-lite issue's generator,
``datasets/synth/indoor.py``): mapping flight -> global map, testing flight at 30 Hz + synthetic
200 Hz IMU -> EKF trajectory (issue 9, "Synthetic indoor flights").

    python benchmarks/navigation_indoor.py [--model segmap.onnx] [--maskrcnn maskrcnn.onnx] [--seconds 20]
        [--calibrated-imu] [--no-guards] [--refine-iterations N] [--cache segments.pkl]

Masks: the ground-truth instance masks of the generator (``annotations.json``) unless ``--maskrcnn``
gives an exported Mask R-CNN-lite; segments then come from ``uavloc.segments.extraction`` (thesis
settings: People dropped, 900 raw points, 5 cm voxels). The IMU is synthesised from the testing
flight's poses (camera = body with the forward mount, ADIS16448 noise). Descriptors: eigenvalue
features and, with --model, the SegMap CNN. Centroid modes as in navigation_synthetic.py.

The filter's bias prior is the config's (an uncalibrated IMU: 1 deg/s, 0.2 m/s^2), or with
``--calibrated-imu`` that of biases estimated at rest before take-off (0.05 deg/s, 0.02 m/s^2; the
synthetic IMU starts unbiased). ``--cache`` keeps the front end's segments of both flights in a
pickle (segmenter runs take minutes), reused while the room, flights and segmenter are unchanged.
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from datasets.segmap.flights import CocoInstanceMasks, instance_ids_by_iou  # noqa: E402
from datasets.synth.indoor import CLASSES  # noqa: E402
from uavloc.geometry import invert, matrix_to_quat  # noqa: E402
from uavloc.imu.synthetic import Trajectory, synthesize_imu  # noqa: E402
from uavloc.navigation.config import (  # noqa: E402
    InitConfig,
    NavigationConfig,
    load_navigation_config,
    parse_overrides,
)
from uavloc.navigation.evaluation import dead_reckoning, trajectory_errors  # noqa: E402
from uavloc.navigation.frontend import SegmentFrontEnd, load_rgbd, read_rgbd_sequence  # noqa: E402
from uavloc.navigation.maps import DESCRIPTOR_FRAMES, build_global_map, descriptor_rotation  # noqa: E402
from uavloc.navigation.pipeline import Navigator, run_navigation  # noqa: E402
from uavloc.navigation.synthetic_scene import T_BC_FORWARD  # noqa: E402
from uavloc.segments.eigen_features import eigen_features  # noqa: E402


def segment_flight(seq: Path, maskrcnn: str | None):
    """Segments of every frame of a flight, and the mean seconds per frame of masks + extraction."""
    items, camera, scale = read_rgbd_sequence(seq)
    table = CocoInstanceMasks(seq)
    if maskrcnn:
        front = SegmentFrontEnd.from_onnx(maskrcnn, camera)
        segment = front.masks
    else:
        front = SegmentFrontEnd(None, camera, class_names=table.class_names)  # People is dropped (dynamic)
    frames, busy, scoring = [], 0.0, [0.0]
    for it in items:
        gt = table[it.name]
        if maskrcnn:  # predicted masks, each scored against the generator's instances by mask IoU

            def masks_with_ids(rgb, gt=gt):
                masks, labels, scores = segment(rgb)
                start = time.perf_counter()
                ids = instance_ids_by_iou(masks, gt[0], gt[3])
                scoring[0] += time.perf_counter() - start  # not part of the loop's cost
                return masks, labels, scores, ids

            front.masks = masks_with_ids
        else:
            front.masks = lambda rgb, r=gt: r
        rgb, depth = load_rgbd(it, scale)
        start = time.perf_counter()
        frames.append(front(rgb, depth, it.t, it.T_wc))
        busy += time.perf_counter() - start
    return frames, camera, (busy - scoring[0]) / max(len(items), 1)


def _load_cache(path: str | None, key: dict):
    if not path or not Path(path).is_file():
        return None
    with open(path, "rb") as handle:
        stored_key, payload = pickle.load(handle)
    return payload if stored_key == key else None


def _save_cache(path: str, key: dict, payload) -> None:
    tmp = Path(f"{path}.tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    with open(tmp, "wb") as handle:
        pickle.dump((key, payload), handle, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(path)


def add_room_args(ap: argparse.ArgumentParser) -> None:
    """The room, flights, segmenter and cache options shared by the indoor navigation benchmarks."""
    ap.add_argument("--root", default="data/nav_indoor")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--mapping-seconds", type=float, default=24.0)
    ap.add_argument("--room-seed", type=int, default=0)
    ap.add_argument("--maskrcnn", help="maskrcnn .onnx (default: ground-truth masks)")
    ap.add_argument("--cache", help="pickle of the front end's segments (written once, then reused)")
    ap.add_argument(
        "--nav-set", action="append", default=[], metavar="KEY=VALUE",
        help="a NavigationConfig key for every run, VALUE as JSON (e.g. full_state_min_matches=3, match.k=3)",
    )  # fmt: skip


def with_nav_set(cfg: NavigationConfig, args: argparse.Namespace) -> NavigationConfig:
    """``cfg`` with the ``--nav-set`` overrides (dotted keys, checked like ``uavloc navigate --set``)."""
    if not args.nav_set:
        return cfg
    return load_navigation_config(None, parse_overrides(args.nav_set, "--nav-set"), base=cfg)


def room_segments(args: argparse.Namespace):
    """Render (or load) the room, then the front end's segments of both flights, from ``--cache``
    when it holds this room and segmenter. Returns (mapping, testing, camera, front-end s/frame)."""
    from datasets.synth.indoor import IndoorConfig, write_indoor_dataset

    root = Path(args.root)
    cfg = IndoorConfig(
        rooms=1, seed=args.room_seed, mapping_seconds=args.mapping_seconds, testing_seconds=args.seconds
    )
    start = time.perf_counter()
    write_indoor_dataset(root, cfg)  # resumable: an existing flight is kept
    print(f"indoor room rendered/loaded in {time.perf_counter() - start:.1f} s")
    key = {"maskrcnn": str(args.maskrcnn), "seconds": args.seconds, "mapping": args.mapping_seconds,
           "room": args.room_seed}  # fmt: skip
    cached = _load_cache(args.cache, key)
    if cached is not None:
        print(f"front end segments from {args.cache} (timed when written)")
        return cached
    mapping, camera, _ = segment_flight(root / "room000_mapping", args.maskrcnn)
    testing, _, front_s = segment_flight(root / "room000_testing", args.maskrcnn)
    if args.cache:
        _save_cache(args.cache, key, (mapping, testing, camera, front_s))
    return mapping, testing, camera, front_s


def flight_imu(t: np.ndarray, T_wc: np.ndarray):
    """The 200 Hz synthetic IMU of a flight from its frames' times and reference camera poses
    [n, 4, 4] (camera = body with the forward mount): (imu, truth, body poses T_wb at the frames)."""
    T_wb = np.asarray(T_wc) @ invert(T_BC_FORWARD)
    traj = Trajectory(np.asarray(t, dtype=np.float64), T_wb[:, :3, 3], matrix_to_quat(T_wb[:, :3, :3]))
    imu, truth, _ = synthesize_imu(traj, rate_hz=200.0, seed=1)
    return imu, truth, T_wb


def describe(frames, kind, frame_kind: str = "world"):
    codes = np.random.default_rng(0).standard_normal((4096, 16))
    for f in frames:
        if kind == "oracle":  # per-instance code + noise: isolates geometry from descriptor quality
            rng = np.random.default_rng(len(f))
            code = np.where((f.instance_ids >= 0)[:, None], codes[f.instance_ids % 4096],
                            rng.standard_normal((len(f), 16)))  # a mask of no instance matches nothing  # fmt: skip
            f.descriptors = (code + 0.05 * rng.standard_normal((len(f), 16))).astype(np.float32)
            continue
        if len(f) == 0:
            f.descriptors = np.zeros((0, 7 if kind == "eigen" else kind.descriptor_dim), np.float32)
            continue
        elif kind == "eigen":
            f.descriptors = np.nan_to_num(eigen_features(f.points, f.seg_index, len(f))).astype(np.float32)
        else:  # SegMap sees world-oriented points (descriptor_frame "world"): the mapping pose here
            f.descriptors = kind.describe(f.segments(descriptor_rotation(frame_kind, f.T_wc)))


def _thin_objects(frames: list, every: int, between: str, labels: tuple[int, ...]) -> list:
    """Objects on one frame in ``every``; the frames between keep only their structure segments
    (class ids ``labels``: ``walls``, what the live loop's fill stage gives them) or are left out
    (``drop``)."""
    out = []
    for k, f in enumerate(frames):
        if k % every == 0:
            out.append(f)
        elif between == "walls":
            out.append(f.subset(np.isin(f.labels, labels)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_room_args(ap)
    ap.add_argument("--model", help="segmap .onnx")
    ap.add_argument("--plots", help="folder for Fig. 3.20-3.23 style plots of the first run")
    ap.add_argument(
        "--write-euroc",
        help="also write the testing flight's IMU and ground truth as EuRoC CSVs here (for uavloc navigate)",
    )
    ap.add_argument("--calibrated-imu", action="store_true", help="bias prior of an IMU calibrated at rest")
    ap.add_argument(
        "--no-guards",
        action="store_true",
        help="min_overlap 0 and lone_match_max_sigma_m inf (both checks off)",
    )
    ap.add_argument(
        "--descriptor-frame", choices=DESCRIPTOR_FRAMES, default="world",
        help="orientation of the points SegMap sees (NavigationConfig.descriptor_frame)",
    )  # fmt: skip
    ap.add_argument("--refine-iterations", type=int, help="centroid fit iterations (default: the config's)")
    ap.add_argument(
        "--objects-every", type=int, default=1,
        help="keep the objects on one frame in N only, as a segmenter on 1 frame in N (live: fill_dropped_frames)",
    )  # fmt: skip
    ap.add_argument(
        "--between", choices=["walls", "drop"], default="walls",
        help="--objects-every: the frames between keep their structure segments (walls) or are left out (drop)",
    )  # fmt: skip
    args = ap.parse_args()
    print(f"machine: {machine()}")
    mapping, testing, camera, front_s = room_segments(args)
    print(
        f"front end ({'Mask R-CNN' if args.maskrcnn else 'ground-truth'} masks + extraction): {1000 * front_s:.1f} ms/frame"
    )
    imu, truth, _ = flight_imu([f.t for f in testing], np.stack([f.T_wc for f in testing]))
    t_imu = imu.seconds()
    if args.write_euroc:  # same clock as the frames' timestamp_s (t0 = 0 ns)
        from uavloc.imu.euroc import GroundTruth, write_euroc_groundtruth, write_euroc_imu

        out = Path(args.write_euroc)
        write_euroc_imu(out / "imu0" / "data.csv", imu)
        write_euroc_groundtruth(out / "state_groundtruth_estimate0" / "data.csv",
                                GroundTruth(imu.t_ns, truth.p, truth.q, truth.v))  # fmt: skip
        print(f"EuRoC IMU + ground truth of the testing flight: {out}")
    for f in testing:
        f.T_wc = None  # the navigator must not see the poses
    if args.objects_every > 1:
        labels = with_nav_set(NavigationConfig(), args).structure_ids(CLASSES)  # the run's classes
        testing = _thin_objects(testing, args.objects_every, args.between, labels)
        print(f"objects on 1 frame in {args.objects_every}; the frames between: {args.between}")
    print(f"mapping: {len(mapping)} frames, {sum(len(f) for f in mapping)} segments; testing: {len(testing)} frames, "
          f"{np.mean([len(f) for f in testing]):.1f} segments/frame; IMU {len(imu)} samples")  # fmt: skip
    kinds: dict[str, object] = {"oracle": "oracle", "eigen": "eigen"}
    if args.model:
        from uavloc.segments.descriptor import SegmentDescriber

        kinds["segmap"] = SegmentDescriber(args.model)
    rows, first = [], True
    for name, kind in kinds.items():
        # SegMap describes the testing flight in flight (Navigator), with the predicted attitude
        online = name == "segmap"
        d0 = time.perf_counter()
        describe(mapping, kind, args.descriptor_frame)
        desc_s = (time.perf_counter() - d0) / len(mapping)  # timed on the mapping frames
        if not online:
            describe(testing, kind)
        gmap = build_global_map(mapping, meta={"class_names": CLASSES})  # structure_classes look here
        n_obs = sum(len(f) for f in testing)
        init = InitConfig(sigma_bg_deg_s=0.05, sigma_ba_m_s2=0.02) if args.calibrated_imu else InitConfig()
        for mode in ("nn", "nn, no PnP", "none"):
            if mode == "nn":
                cfg_nav = NavigationConfig(init=init)
            elif mode == "nn, no PnP":  # centroid (landmark) updates only, also with >= 4 matches
                cfg_nav = NavigationConfig(init=init, use_pnp=False)
            else:
                cfg_nav = NavigationConfig(init=init, centroid_refinement="none", pnp_image_point="mask_centre",
                                           pose_sigma_floor_m=0.25, pose_sigma_floor_deg=3.0, landmark_sigma_m=0.3)  # fmt: skip
            if args.no_guards:  # the loop before the shape-overlap check and the lone-match rule
                cfg_nav = dataclasses.replace(cfg_nav, min_overlap=0.0, lone_match_max_sigma_m=float("inf"))
            if args.refine_iterations:
                cfg_nav = dataclasses.replace(cfg_nav, refine_iterations=args.refine_iterations)
            cfg_nav = with_nav_set(dataclasses.replace(cfg_nav, descriptor_frame=args.descriptor_frame), args)
            if online:
                for f in testing:
                    f.descriptors = None
            nav = Navigator(gmap, camera, T_BC_FORWARD, cfg_nav, kind.describe if online else None)
            nav.initialize(0.0, truth.p[0], truth.v[0], truth.q[0])
            res = run_navigation(nav, imu, t_imu, testing)
            e = trajectory_errors(t_imu, res.p, res.q, truth)
            dg = res.diagnostics
            n_match, n_corr = sum(r["n_matches"] for r in dg), sum(r["n_correct"] for r in dg)
            ge4 = [r for r in dg if r["n_matches"] >= 4]
            rows.append([name, mode, len(gmap), f"{n_corr / max(n_match, 1):.3f}", f"{n_corr / max(n_obs, 1):.3f}",
                         f"{np.mean([r['kind'] == 'pose' for r in ge4]) if ge4 else float('nan'):.3f}",
                         f"{np.mean([r['accepted'] for r in dg]):.3f}", e["position_rmse_m"],
                         *[f"{v:.3f}" for v in e["position_rmse_axis_m"]], e["attitude_rmse_deg"], e["max_position_error_m"],
                         f"{len(dg) / res.stats['wall_s']:.0f}", f"{1.0 / desc_s:.0f}",
                         f"{1.0 / (front_s + (0.0 if online else desc_s) + res.stats['wall_s'] / len(dg)):.1f}"])  # fmt: skip
            if first and args.plots:
                from uavloc.navigation.outputs import plot_run

                p_dr, _ = dead_reckoning(imu, t_imu, truth.p[0], truth.v[0], truth.q[0])
                print("plots:", ", ".join(map(str, plot_run(args.plots, res, truth.p, p_dr))))
                first = False
    p_dr, q_dr = dead_reckoning(imu, t_imu, truth.p[0], truth.v[0], truth.q[0])
    dr = trajectory_errors(t_imu, p_dr, q_dr, truth)
    print_table(
        f"Rendered indoor room, {args.seconds:.0f} s testing flight at 30 Hz, {'Mask R-CNN' if args.maskrcnn else 'ground-truth'} masks, "
        f"{'calibrated' if args.calibrated_imu else 'uncalibrated'} IMU bias prior{', guards off' if args.no_guards else ''}"
        f"{f', {args.refine_iterations} fit iterations' if args.refine_iterations else ''}"
        f"{', SegMap on camera-frame points' if args.descriptor_frame == 'camera' else ''} "
        f"(IMU only: RMSE {dr['position_rmse_m']:.2f} m, final {dr['final_position_error_m']:.2f} m)",
        ["descriptor", "centroids", "map segs", "match prec", "match recall", "PnP success", "accepted", "pos RMSE m",
         "x", "y", "z", "att RMSE deg", "max err m", "loop frames/s", "descriptor frames/s",
         "full loop frames/s"],
        rows,
    )  # fmt: skip


if __name__ == "__main__":
    main()
