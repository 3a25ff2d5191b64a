"""The dual-thread tracker: converges over a flight, keeps order with a slow renderer, survives bad frames."""

from __future__ import annotations

import re
import threading
import time

import numpy as np
import pytest

from uavloc.geometry.se3 import se3_exp
from uavloc.localization.extractor import GreyExtractor
from uavloc.localization.flight import FlightConfig, FlightTracker, Frame
from uavloc.localization.localizer import LocalizerConfig
from uavloc.metrics.pose import pose_errors

# Grey-intensity LM (no trained model needed): few hypotheses keep the test fast.
LOCALIZER = dict(
    robust_scale=0.1, n_anchors=400, yaw_offsets_deg=(0,), pitch_offsets_deg=(0,), cold_yaw_offsets_deg=(0, -2, 2),
    cold_pitch_offsets_deg=(0,), cold_translation_m=0.0, max_cost=0.02, damping=(1e-3,) * 6,
)  # fmt: skip


def _factory(scene, delay_s: float = 0.0, fail_at: set[int] | None = None):
    calls = {"n": 0}

    def make():
        from uavloc.render import Renderer

        renderer = Renderer(64, 48)

        def render(camera, T_cw):
            calls["n"] += 1
            if delay_s:
                time.sleep(delay_s * (1 + (calls["n"] % 3)))  # uneven, slow renders
            if fail_at and calls["n"] - 1 in fail_at:
                from uavloc.errors import InputError

                raise InputError("camera outside the map (test)")
            return renderer.render(scene, camera, T_cw)

        return render

    return make


def _frames(flight, drop: set[int] = frozenset()):
    _, poses, images, _ = flight
    return [Frame(i, f"{i:05d}.png", 0.1 * i, None if i in drop else images[i], "missing" if i in drop else "")
            for i in range(len(poses))]  # fmt: skip


def _tracker(flight, scene, flight_config: FlightConfig | None = None, **factory):
    camera = flight[0]
    cfg = LocalizerConfig(**LOCALIZER)
    return FlightTracker(
        GreyExtractor(),
        _factory(scene, **factory),
        camera,
        cfg,
        flight_config or FlightConfig(lag=2, reference_every=1),
    )


def test_tracker_follows_the_flight(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    T0 = se3_exp(np.array([0.01, -0.01, 0.005, 2.0, -2.0, 1.0])) @ poses[0]
    rows = _tracker(flight, scene).run(_frames(flight), T0)
    assert [r.index for r in rows] == list(range(len(poses)))
    err = pose_errors(np.stack([r.T_cw for r in rows]), poses)
    prior = pose_errors(T0[None], poses[:1])["translation_m"][0]
    assert np.mean([r.accepted for r in rows]) >= 0.8
    assert np.median(err["translation_m"]) < 0.5 * prior
    assert np.median(err["rotation_deg"]) < 0.5


def test_slow_renderer_gives_the_same_rows_in_order(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    T0 = se3_exp(np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])) @ poses[0]
    fast = _tracker(flight, scene).run(_frames(flight)[:6], T0)
    result = {}
    thread = threading.Thread(
        target=lambda: result.update(rows=_tracker(flight, scene, delay_s=0.03).run(_frames(flight)[:6], T0))
    )
    thread.start()
    thread.join(timeout=120)
    assert not thread.is_alive(), "the tracker deadlocked with a slow renderer"
    slow = result["rows"]
    assert [r.index for r in slow] == list(range(6))
    # The reference of frame i depends only on frame i-2's estimate, never on timing: same poses.
    for a, b in zip(fast, slow):
        np.testing.assert_allclose(a.T_cw, b.T_cw, atol=1e-9)
        assert slow[-1].timings_ms["render_ms"] >= 25


def test_query_feature_threads_change_nothing_but_timing(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    T0 = se3_exp(np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])) @ poses[0]
    inline = _tracker(flight, scene, FlightConfig(lag=2, query_workers=0)).run(_frames(flight)[:7], T0)
    for workers in (1, 3):
        ahead = _tracker(flight, scene, FlightConfig(lag=2, query_workers=workers)).run(
            _frames(flight)[:7], T0
        )
        assert [r.index for r in ahead] == list(range(7))
        for a, b in zip(inline, ahead):
            np.testing.assert_allclose(a.T_cw, b.T_cw, atol=1e-9)
            assert b.timings_ms["latency_ms"] >= b.timings_ms["lm_ms"]


def test_frames_decoded_on_use_give_the_same_rows(flight, terrain_scene):
    from uavloc.errors import DataError

    scene, _ = terrain_scene
    _, poses, images, _ = flight

    def broken():
        raise DataError("corrupt.png: unreadable image")

    decoded = _frames(flight)[:5]
    lazy = [Frame(f.index, f.name, f.timestamp, None, load=lambda im=images[f.index]: im) for f in decoded]
    lazy[2] = Frame(2, "00002.png", 0.2, None, load=broken)
    a = _tracker(flight, scene).run(decoded, poses[0])
    b = _tracker(flight, scene).run(lazy, poses[0])
    assert not b[2].accepted and "image unreadable or missing: corrupt.png" in b[2].reason
    np.testing.assert_allclose(a[1].T_cw, b[1].T_cw, atol=1e-9)
    assert b[4].accepted


def test_reused_references_save_renders_and_still_track(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    T0 = se3_exp(np.array([0.01, -0.01, 0.005, 2.0, -2.0, 1.0])) @ poses[0]
    renders = {"n": 0}
    factory = _factory(scene)

    def counting():
        render = factory()

        def wrapped(camera, T_cw):
            renders["n"] += 1
            return render(camera, T_cw)

        return wrapped

    tracker = _tracker(flight, scene, FlightConfig(lag=2, reference_every=3))
    tracker.make_render = counting
    rows = tracker.run(_frames(flight), T0)
    reused = [bool(r.timings_ms["reference_reused"]) for r in rows]
    assert renders["n"] == len(rows) - sum(reused) and sum(reused) >= len(rows) // 3
    assert not reused[0]
    for i, r in enumerate(rows):  # a reference never serves more than reference_every frames
        assert not all(reused[max(0, i - 2) : i + 1]) or i < 2
        if reused[i]:
            assert r.timings_ms["render_ms"] == 0.0
    err = pose_errors(np.stack([r.T_cw for r in rows]), poses)
    assert np.mean([r.accepted for r in rows]) >= 0.8 and np.median(err["rotation_deg"]) < 0.5
    # Rendering ahead keeps the rows independent of timing: a slow renderer gives the same poses.
    slow = _tracker(flight, scene, FlightConfig(lag=2, reference_every=3), delay_s=0.02).run(
        _frames(flight), T0
    )
    for a, b in zip(rows, slow):
        np.testing.assert_allclose(a.T_cw, b.T_cw, atol=1e-9)


def test_a_rejection_gets_a_fresh_reference_within_the_lag(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    rows = _tracker(flight, scene, FlightConfig(lag=2, reference_every=6)).run(
        _frames(flight, drop={7}), poses[0]
    )
    reused = [bool(r.timings_ms["reference_reused"]) for r in rows]
    assert not rows[7].accepted
    assert reused[8] and not reused[9]  # frame 9 is the first to see frame 7's rejection (lag 2)
    assert not reused[6] and not reused[0]  # the scheduled references
    assert rows[-1].accepted


def test_a_reference_is_not_reused_after_a_rejection_or_a_big_move(flight, terrain_scene):
    from uavloc.localization.flight import _Reference
    from uavloc.localization.motion import ConstantVelocity

    scene, _ = terrain_scene
    _, poses, _, _ = flight
    tracker = _tracker(flight, scene, FlightConfig(reference_every=4, reference_max_shift_m=10.0))
    last = _Reference(5, poses[5], None, None, None, "", 1.0, 1.0)
    ok = (ConstantVelocity(), True)
    assert tracker._reuse(last, 6, poses[5], ok)
    assert not tracker._reuse(last, 9, poses[5], ok)  # 4 frames old
    assert not tracker._reuse(last, 6, poses[5], (ConstantVelocity(), False))  # frame i - lag rejected
    moved = se3_exp(np.array([0, 0, 0, 11.0, 0, 0])) @ poses[5]
    turned = se3_exp(np.array([0, 0, np.radians(9.0), 0, 0, 0])) @ poses[5]
    assert not tracker._reuse(last, 6, moved, ok) and not tracker._reuse(last, 6, turned, ok)


def test_dropped_frames_and_failed_renders_get_rows_and_tracking_recovers(flight, terrain_scene):
    scene, _ = terrain_scene
    _, poses, _, _ = flight
    rows = _tracker(flight, scene, fail_at={6}).run(_frames(flight, drop={3}), poses[0])
    assert len(rows) == len(poses)
    assert not rows[3].accepted and rows[3].reason == "missing"
    assert not rows[6].accepted and "render failed" in rows[6].reason
    assert rows[3].wide_search is False and rows[4].wide_search is True  # a rejection widens the next search
    assert rows[-1].accepted
    err = pose_errors(rows[-1].T_cw[None], poses[-1:])
    assert err["translation_m"][0] < 3.0


def test_a_teleport_is_rejected_not_followed(flight, terrain_scene):
    scene, _ = terrain_scene
    camera, poses, images, _ = flight
    frames = _frames(flight)[:6]
    # frame 4 shows a view 200 m away: the estimate must not jump there.
    jumped = se3_exp(np.array([0, 0, 0, 200.0, 0, 0])) @ poses[4]
    from uavloc.render import Renderer

    with Renderer(64, 48) as r:
        frames[4] = Frame(4, "00004.png", 0.4, r.render(scene, camera, jumped).rgb)
    tracker = _tracker(flight, scene)
    tracker.config.max_jump_m = 15.0
    tracker.config.velocity_damping = 1.0  # full constant velocity: the solve reaches the teleported view
    rows = tracker.run(frames, poses[0])
    assert not rows[4].accepted
    err = pose_errors(rows[4].T_cw[None], poses[4:5])["translation_m"][0]
    assert err < 10.0  # it kept the motion prediction
    assert "no solution within 15 m / 20 deg" in rows[4].reason
    assert rows[4].T_solved is not None  # the optimiser's (rejected) answer is still reported


@pytest.mark.parametrize("bad", ["nan", "shape"])
def test_bad_initial_pose_is_a_one_line_error(bad, flight):
    from uavloc.errors import InputError
    from uavloc.localization.pipeline import initial_pose

    T = np.full((4, 4), np.nan) if bad == "nan" else np.eye(3)
    with pytest.raises(InputError, match="T_init must be a finite 4x4 pose"):
        initial_pose(None, 0, 0, 0, T_init=T)


@pytest.mark.parametrize(
    "field, value, says",
    [("lag", 0, "FlightConfig.lag=0 (--lag): must be >= 1"),
     ("reference_every", 0, "(--reference-every): must be >= 1"),
     ("velocity_damping", 1.5, "velocity_damping=1.5: must be in [0, 1]"),
     ("max_jump_m", float("nan"), "max_jump_m=nan: must be a finite number > 0"),
     ("query_workers", -1, "query_workers=-1: must be >= 0")],
)  # fmt: skip
def test_flight_settings_the_tracker_cannot_run_with_are_refused(field, value, says):
    from uavloc.errors import InputError

    with pytest.raises(InputError, match=re.escape(says)):
        FlightConfig(**{field: value})


def test_localize_refuses_a_zero_lag_before_loading_the_model(tmp_path):
    from tests.conftest import run_module

    result = run_module(
        "uavloc", "localize", "--model", str(tmp_path / "missing.onnx"), "--sequence", str(tmp_path),
        "--out", str(tmp_path / "out"), "--lag", "0",
    )  # fmt: skip
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "(--lag): must be >= 1" in result.stderr


def test_overlay_video_has_one_frame_per_row(flight, terrain_scene, renderer, tmp_path):
    import cv2

    from uavloc.localization.overlay import write_overlay_video
    from uavloc.localization.pipeline import FlightResult, TargetObservations

    scene, geomap = terrain_scene
    camera, poses, _, _ = flight
    frames = _frames(flight, drop={2})[:5]
    rows = _tracker(flight, scene).run(frames, poses[0])
    result = FlightResult("test", rows, geomap.frame, camera, poses, TargetObservations(), 0, 1.0)
    path = write_overlay_video(result, frames, lambda c, T: renderer.render(scene, c, T), tmp_path / "ar.avi")
    video = cv2.VideoCapture(str(path))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == len(rows)
    ok, first = video.read()
    assert ok and first.shape == (camera.height, camera.width, 3)


def test_agreement_rule_accepts_above_max_cost_only_when_enough_hypotheses_agree(flight, terrain_scene):
    scene, _ = terrain_scene
    camera, poses, _, _ = flight
    tracker = _tracker(flight, scene)
    cfg = tracker.localizer.config
    frames = _frames(flight)[:3]
    cfg.max_cost, cfg.agreed_max_cost, cfg.min_agreement = 0.0, 1e9, 1  # the cost alone rejects all
    rows = tracker.run(frames, poses[0])
    assert all(r.accepted for r in rows) and all(1 <= r.agreement <= cfg.keep_top_k for r in rows)
    cfg.min_agreement = cfg.keep_top_k + 1  # unreachable
    rows = tracker.run(frames, poses[0])
    assert not any(r.accepted for r in rows)
    assert all(f"hypotheses agree; {cfg.keep_top_k + 1} allow up to" in r.reason for r in rows)
