"""The whole loop on a synthetic segment arena with a synthetic 200 Hz IMU, and the CLI on files."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from uavloc.cli import main
from uavloc.imu.euroc import GroundTruth, write_euroc_groundtruth, write_euroc_imu
from uavloc.navigation.config import NavigationConfig, load_navigation_config
from uavloc.navigation.evaluation import dead_reckoning, trajectory_errors
from uavloc.navigation.frames_io import load_frames, save_frames
from uavloc.navigation.maps import FrameSegments
from uavloc.navigation.pipeline import Navigator, run_navigation
from uavloc.navigation.synthetic_scene import make_synthetic_flight


@pytest.fixture(scope="module")
def flight():
    return make_synthetic_flight(duration_s=8.0, seed=0)


def test_full_loop_tracks_the_flight_far_better_than_imu_only(flight):
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, NavigationConfig())
    tr = flight.truth
    nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
    res = run_navigation(nav, flight.imu, flight.t_imu, flight.frames)
    err = trajectory_errors(flight.t_imu, res.p, res.q, tr)
    p_dr, q_dr = dead_reckoning(flight.imu, flight.t_imu, tr.p[0], tr.v[0], tr.q[0])
    dr = trajectory_errors(flight.t_imu, p_dr, q_dr, tr)
    assert err["position_rmse_m"] < 0.1 and err["attitude_rmse_deg"] < 1.0  # measured 0.024 m, 0.2 deg
    assert dr["final_position_error_m"] > 5 * err["final_position_error_m"]
    rows = res.diagnostics
    kinds = {r["kind"] for r in rows}
    assert {"pose", "landmarks"} <= kinds  # PnP with >= 4 matches, centroid updates below
    n_m = sum(r["n_matches"] for r in rows)
    assert n_m > 0 and sum(r["n_correct"] for r in rows) / n_m > 0.95  # oracle descriptors: near-perfect
    assert np.mean([r["accepted"] for r in rows]) > 0.9
    assert res.stats["spd_repairs"] == 0 and np.isfinite(res.stats["realtime_factor"])  # speed: benchmarks/


def test_thesis_mode_raw_centroids_is_biased(flight):
    """Raw map centroids against partial views (the thesis's method) err more than the fitted ones."""
    tr = flight.truth
    out = {}
    for mode in ("nn", "none"):
        cfg = NavigationConfig(centroid_refinement=mode, use_pnp=False)
        nav = Navigator(flight.global_map, flight.camera, flight.T_bc, cfg)
        nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
        res = run_navigation(nav, flight.imu, flight.t_imu, flight.frames[:90])
        out[mode] = trajectory_errors(flight.t_imu[:600], res.p[:600], res.q[:600], tr)["position_rmse_m"]
    assert out["none"] > 2 * out["nn"]


def _navigator_at(flight, frame, **cfg):
    """A navigator holding the true state at ``frame.t`` (one IMU sample there), ready for add_frame."""
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, NavigationConfig(**cfg))
    gt = flight.truth.resample(np.array([frame.t]))
    nav.initialize(frame.t, gt.p[0], gt.v[0], gt.q[0])
    nav.add_imu(frame.t, np.zeros(3), np.array([0.0, 0.0, 9.81]))
    return nav


def test_a_bled_mask_is_dropped_by_its_overlap_and_its_spill_does_not_move_the_point(flight):
    """A mask that spilt onto a neighbour (its depth points: the object's plus twice as many of the
    neighbour's) still matches its map segment, but only a third of it overlaps that segment: the
    overlap check drops it; with the check off, the point measured is the overlapping part's centroid,
    not the whole mask's (which the spill drags over a metre)."""
    frame = next(f for f in flight.frames[30:] if len(f) >= 4)
    own, other = frame.segment(0), frame.segment(1)
    bled = FrameSegments.from_list(
        frame.t, [np.concatenate([own, other[: 2 * len(own)]])], frame.labels[:1], frame.centres_px[:1],
        descriptors=frame.descriptors[:1], instance_ids=frame.instance_ids[:1],
    )  # fmt: skip
    spill = np.linalg.norm(bled.segment(0).mean(0) - own.mean(0))
    assert spill > 1.0
    p_true = flight.truth.resample(np.array([frame.t])).p[0]
    gated = _navigator_at(flight, frame).add_frame(copy.deepcopy(bled))
    assert gated["n_low_overlap"] == 1 and gated["n_matches"] == 0 and gated["kind"] == "none"
    used = _navigator_at(flight, frame, min_overlap=0.0).add_frame(copy.deepcopy(bled))
    assert used["n_low_overlap"] == 0 and used["n_matches"] == 1 and used["kind"] == "landmarks"
    p_meas = np.array([used["p_meas_x"], used["p_meas_y"], used["p_meas_z"]])
    assert np.linalg.norm(p_meas - p_true) < 0.15 * spill
    clean = _navigator_at(flight, frame).add_frame(copy.deepcopy(frame))
    assert clean["n_low_overlap"] == 0 and clean["n_matches"] == len(frame)
    from uavloc.errors import ConfigError

    with pytest.raises(ConfigError, match="min_overlap"):
        NavigationConfig(min_overlap=1.5)


def test_a_lone_match_waits_while_the_prediction_is_uncertain(flight):
    """One matched segment and nothing to cross-check it: used while sigma_p is small, skipped once
    the predicted position is uncertain to more than ``lone_match_max_sigma_m``."""
    from uavloc.navigation.config import InitConfig

    frame = next(f for f in flight.frames[30:] if len(f) >= 4)
    one = FrameSegments.from_list(frame.t, [frame.segment(0)], frame.labels[:1], frame.centres_px[:1],
                                  descriptors=frame.descriptors[:1], instance_ids=frame.instance_ids[:1])  # fmt: skip
    sure = _navigator_at(flight, frame).add_frame(copy.deepcopy(one))
    unsure = _navigator_at(flight, frame, init=InitConfig(sigma_p_m=2.0)).add_frame(copy.deepcopy(one))
    allowed = _navigator_at(flight, frame, init=InitConfig(sigma_p_m=2.0), lone_match_max_sigma_m=np.inf)
    assert sure["n_matches"] == 1 and sure["kind"] == "landmarks" and sure["accepted"]
    assert unsure["n_matches"] == 1 and unsure["kind"] == "none" and not unsure["accepted"]
    assert allowed.add_frame(copy.deepcopy(one))["kind"] == "landmarks"


def test_few_matches_correct_position_and_velocity_only(flight):
    """A frame with fewer matches than ``full_state_min_matches`` moves position (and velocity) but
    not the attitude or the biases; with the threshold at 1 the same frame moves the attitude too."""
    from uavloc.errors import ConfigError
    from uavloc.geometry import so3_log

    frame = next(f for f in flight.frames[30:] if len(f) >= 4)
    one = FrameSegments.from_list(frame.t, [frame.segment(0)], frame.labels[:1], frame.centres_px[:1],
                                  descriptors=frame.descriptors[:1], instance_ids=frame.instance_ids[:1])  # fmt: skip
    one.segment(0)[:] += [0.05, -0.04, 0.03]  # a centroid off by a few cm: something to correct
    for threshold, attitude_moves in ((3, False), (1, True)):
        nav = _navigator_at(flight, frame, full_state_min_matches=threshold)
        before = nav.ekf.snapshot()
        row = nav.add_frame(copy.deepcopy(one))
        after = nav.ekf.state
        assert row["accepted"] and row["n_matches"] == 1
        assert np.linalg.norm(after.p - before.p) > 1e-3
        moved = (
            np.abs(so3_log(before.R.T @ after.R)).max() > 1e-9 or np.abs(after.ba - before.ba).max() > 1e-9
        )
        assert moved == attitude_moves
    with pytest.raises(ConfigError, match="full_state_min_matches"):
        NavigationConfig(full_state_min_matches=0)


def test_config_file_and_overrides(tmp_path):
    path = tmp_path / "nav.json"
    path.write_text(json.dumps({"match": {"k": 3}, "noise": {"inflation": 2.0}}))
    cfg = load_navigation_config(path, {"pnp.sigma_px": 4.0, "landmark_sigma_m": 0.2})
    assert (
        cfg.match.k == 3
        and cfg.noise.inflation == 2.0
        and cfg.pnp.sigma_px == 4.0
        and cfg.landmark_sigma_m == 0.2
    )
    from uavloc.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown navigation config key 'match.kk'"):
        load_navigation_config(None, {"match.kk": 1})
    # from a base config (the benchmarks' --nav-set): its own values stay unless the file/overrides set them
    base = NavigationConfig(use_pnp=False, landmark_sigma_m=0.3)
    cfg = load_navigation_config(path, {"pnp.sigma_px": 4.0}, base=base)
    assert not cfg.use_pnp and cfg.landmark_sigma_m == 0.3 and cfg.match.k == 3 and cfg.pnp.sigma_px == 4.0
    assert cfg.match.w_desc == base.match.w_desc  # the file's match: {k: 3} keeps the other match keys
    assert load_navigation_config(None, None, base=base) == base


def test_cli_build_map_and_navigate(tmp_path, flight, capsys):
    save_frames(tmp_path / "mapping.npz", flight.mapping_frames, flight.camera)
    save_frames(tmp_path / "frames.npz", flight.frames, flight.camera)
    back, cam, _ = load_frames(tmp_path / "frames.npz")
    assert len(back) == len(flight.frames) and np.allclose(back[5].points, flight.frames[5].points)
    write_euroc_imu(tmp_path / "imu0" / "data.csv", flight.imu)
    tr = flight.truth
    write_euroc_groundtruth(tmp_path / "gt.csv", GroundTruth(flight.imu.t_ns, tr.p, tr.q, tr.v))
    assert (
        main(["build-map", "--segments", str(tmp_path / "mapping.npz"), "--out", str(tmp_path / "map.npz")])
        == 0
    )
    out = tmp_path / "run"
    rc = main(["navigate", "--map", str(tmp_path / "map.npz"), "--imu", str(tmp_path / "imu0"), "--segments",
               str(tmp_path / "frames.npz"), "--groundtruth", str(tmp_path / "gt.csv"), "--out", str(out), "--no-plots"])  # fmt: skip
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    rmse = summary["errors"]["position_rmse_m"]
    assert rmse < 0.1 and summary["imu_only_final_error_m"] > 5 * rmse
    assert (out / "trajectory.csv").read_text().startswith("#timestamp")
    lines = (out / "diagnostics.csv").read_text().splitlines()
    assert len(lines) == len(flight.frames) + 1 and lines[0].startswith("t,n_segments")
    no_map = ["navigate", "--map", str(tmp_path / "nope.npz"), "--imu", str(tmp_path / "imu0"),
              "--segments", str(tmp_path / "frames.npz"), "--out", str(out)]  # fmt: skip
    assert main([*no_map, "--init", "0,0,0,1,0,0,0"]) == 2
    assert "build-map" in capsys.readouterr().err
    assert main(no_map) == 2  # no initial state: refused before the map is read
    assert "no initial state" in capsys.readouterr().err
    for init in ("0,0,0,1,0,0", "0,0,x,1,0,0,0", "0,0,0,inf,0,0,0", "0,0,0,0,0,0,0"):
        assert main([*no_map, "--init", init]) == 2
        assert f"--init {init!r}: give x,y,z,qw,qx,qy,qz" in capsys.readouterr().err


def test_cli_build_map_describes_frames_without_segments(tmp_path, flight, monkeypatch):
    """A mapping frame where the segmenter found nothing gets a [0, D] descriptor array, not an error."""
    import copy

    from uavloc.navigation import cli
    from uavloc.navigation.maps import FrameSegments, SegmentMap

    frames = [copy.copy(f) for f in flight.mapping_frames[:6]]
    for f in frames:
        f.descriptors = None
    empty = FrameSegments.from_list(frames[-1].t + 0.2, [], [], [], T_wc=frames[-1].T_wc)
    save_frames(tmp_path / "mapping.npz", [*frames, empty], flight.camera)
    seen = []

    def describe(segments):  # a numpy stand-in for the SegMap model: centroid + extent
        seen.append(len(segments))
        return np.array([np.r_[s.mean(0), np.ptp(s, 0)] for s in segments], np.float32).reshape(-1, 6)

    monkeypatch.setattr(cli, "_describer", lambda path: describe if path else None)
    args = ["build-map", "--segments", str(tmp_path / "mapping.npz"), "--descriptor", "fake.onnx",
            "--out", str(tmp_path / "map.npz")]  # fmt: skip
    assert main(args) == 0
    assert seen[-1] == 0 and len(seen) == len(frames) + 1
    gmap = SegmentMap.load(tmp_path / "map.npz")
    assert len(gmap) > 0 and gmap.descriptors.shape[1] == 6
