"""run_realtime: the loop against the wall clock with a threaded front end that drops stale frames."""

from __future__ import annotations

import time

import pytest

from uavloc.navigation.config import NavigationConfig
from uavloc.navigation.evaluation import dead_reckoning, trajectory_errors
from uavloc.navigation.pipeline import Navigator, run_navigation
from uavloc.navigation.realtime import run_realtime
from uavloc.navigation.synthetic_scene import make_synthetic_flight


@pytest.fixture(scope="module")
def flight():
    return make_synthetic_flight(duration_s=6.0, seed=1)


def _navigator(flight) -> Navigator:
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, NavigationConfig())
    tr = flight.truth
    nav.initialize(0.0, tr.p[0], tr.v[0], tr.q[0])
    return nav


def _sleeping(seconds: float):
    def stage(frame):
        time.sleep(seconds)  # a front-end stage of known cost (the frames already hold segments)
        return frame

    return stage


def test_a_slow_front_end_drops_stale_frames_and_the_filter_still_tracks(flight):
    tr = flight.truth
    # 2x replay: a frame every 17 ms of wall time against a 2-stage front end of 80 + 20 ms per frame
    res = run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames,
                       [_sleeping(0.08), _sleeping(0.02)], speed=2.0)  # fmt: skip
    st = res.stats
    assert st["frames_offered"] == len(flight.frames)
    # at most 12.5 frames per wall second get through the 80 ms stage; the rest wait and are replaced
    assert st["frames_processed"] <= 12.5 * st["wall_s"] + 1 and st["frames_dropped"] > 0.6 * len(
        flight.frames
    )
    assert (
        st["frames_processed"] + st["frames_dropped"] >= len(flight.frames) - 3
    )  # <= 3 in flight at the end
    # latency (sensor s) at least the two stages at 2x; the diagnostics rows carry it per frame
    assert st["latency_s"]["median"] >= 0.2 * 0.99 and len(res.diagnostics) == st["frames_processed"]
    assert all(r["latency_s"] >= 0.199 for r in res.diagnostics)
    assert st["stage_ms"][0] >= 80 and st["stage_ms"][1] >= 20
    times = [r["t"] for r in res.diagnostics]
    assert times == sorted(times) and len(set(times)) == len(times)  # newest first: never an older frame
    err = trajectory_errors(flight.t_imu, res.p, res.q, tr)
    p_dr, q_dr = dead_reckoning(flight.imu, flight.t_imu, tr.p[0], tr.v[0], tr.q[0])
    dr = trajectory_errors(flight.t_imu, p_dr, q_dr, tr)
    assert err["position_rmse_m"] < 0.3 and dr["position_rmse_m"] > 3 * err["position_rmse_m"]
    assert res.stats["replays"] > 0 and res.stats["spd_repairs"] == 0  # late frames enter by replay


def test_a_fast_front_end_sees_nearly_every_frame_like_the_offline_loop(flight):
    """A 1 ms front end at the recorded rate (a frame every 33 ms): nearly every frame gets through
    (the margin leaves room for a loaded CI machine; the rate itself is measured in benchmarks/)."""
    tr = flight.truth
    res = run_realtime(
        _navigator(flight), flight.imu, flight.t_imu, flight.frames, [_sleeping(0.001)], speed=1.0
    )
    offline = run_navigation(_navigator(flight), flight.imu, flight.t_imu, flight.frames)
    assert res.stats["frames_processed"] >= 0.8 * len(flight.frames)
    rt = trajectory_errors(flight.t_imu, res.p, res.q, tr)["position_rmse_m"]
    off = trajectory_errors(flight.t_imu, offline.p, offline.q, tr)["position_rmse_m"]
    assert rt < 1.5 * off + 0.01, (rt, off)


def test_two_workers_on_the_slow_stage_double_the_rate_and_keep_the_order(flight):
    """An 80 ms first stage against a frame every 17 ms (2x replay): one thread gets 12.5 frames per
    wall second through, two take alternate frames and get twice as many, still in time order."""
    stages = [_sleeping(0.08), _sleeping(0.005)]
    one = run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, stages, speed=2.0)
    two = run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, stages, speed=2.0,
                       stage_workers=[2, 1])  # fmt: skip
    n1, n2 = one.stats["frames_processed"], two.stats["frames_processed"]
    assert n2 >= 1.6 * n1 and n2 <= 25 * two.stats["wall_s"] + 2, (n1, n2)
    times = [r["t"] for r in two.diagnostics]
    assert times == sorted(times) and len(set(times)) == len(times)
    assert two.stats["stage_ms"][0] >= 80 and one.stats["frames_stale"] == 0
    err = trajectory_errors(flight.t_imu, two.p, two.q, flight.truth)["position_rmse_m"]
    assert err < 0.3


def test_a_later_stage_drops_a_frame_overtaken_by_a_newer_one(flight):
    """Two first-stage workers where every other frame takes far longer: the slow ones finish after
    a newer frame went through, and the next stage drops them instead of going back in time."""
    import threading

    lock, calls = threading.Lock(), [0]

    def uneven(frame):
        with lock:
            calls[0] += 1
            slow = calls[0] % 2 == 0
        time.sleep(0.12 if slow else 0.01)
        return frame

    res = run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, [uneven, _sleeping(0.0)],
                       speed=2.0, stage_workers=[2, 1])  # fmt: skip
    assert res.stats["frames_stale"] > 0
    times = [r["t"] for r in res.diagnostics]
    assert times == sorted(times) and len(set(times)) == len(times)


def test_frames_the_slow_stage_has_no_time_for_go_through_the_fill_stage(flight):
    """An 80 ms first stage against a frame every 33 ms (1x replay) with a 2 ms stand-in for it:
    the frames it would drop take the stand-in, so nearly every frame reaches the filter, some
    overtaking an older one that the filter then takes by replay."""
    # 1x, not 2x: at a frame every 17 ms about one run in four on a 2-core CI box got only 111-125
    # of the 177 frames through (threads starved), though the fill worked; 33 ms leaves headroom
    res = run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames,
                       [_sleeping(0.08), _sleeping(0.002)], speed=1.0, fill=_sleeping(0.002))  # fmt: skip
    st = res.stats
    n = len(flight.frames)
    # without the fill about 12.5 frames per wall second get through: 73 of 177 at 1x (37 at
    # 2x, the test above); the margin leaves room for a loaded CI machine (the rate itself is
    # measured in benchmarks/)
    assert st["frames_processed"] >= 0.75 * n and st["frames_dropped"] <= 0.2 * n, st
    assert st["frames_filled"] > 0.5 * n and st["frames_stale"] == 0 and 2 <= st["fill_ms"] < 80, st
    times = [r["t"] for r in res.diagnostics]
    assert len(set(times)) == len(times) and times != sorted(times)  # each once, some out of order
    err = trajectory_errors(flight.t_imu, res.p, res.q, flight.truth)["position_rmse_m"]
    assert err < 0.3 and st["spd_repairs"] == 0


def test_a_failing_stage_raises_in_the_caller(flight):
    def broken(frame):
        raise ValueError("segmenter exploded")

    with pytest.raises(ValueError, match="segmenter exploded"):
        run_realtime(
            _navigator(flight), flight.imu, flight.t_imu, flight.frames, [broken, _sleeping(0.0)], speed=4.0
        )


def test_bad_arguments(flight):
    nav = Navigator(flight.global_map, flight.camera, flight.T_bc, NavigationConfig())
    with pytest.raises(Exception, match="initialise"):
        run_realtime(nav, flight.imu, flight.t_imu, flight.frames, [_sleeping(0.0)])
    with pytest.raises(Exception, match="speed"):
        run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, [_sleeping(0.0)], speed=0)
    with pytest.raises(Exception, match="stage"):
        run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, [])
    with pytest.raises(Exception, match="stage_workers"):
        run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, [_sleeping(0.0)],
                     stage_workers=[0])  # fmt: skip
    with pytest.raises(Exception, match="stage_workers"):
        run_realtime(_navigator(flight), flight.imu, flight.t_imu, flight.frames, [_sleeping(0.0)],
                     stage_workers=[1, 1])  # fmt: skip
