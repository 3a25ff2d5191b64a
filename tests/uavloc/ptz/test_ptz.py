"""PTZ commands against hand geometry, the zoom formula, the simulator's limits, and the arena pipeline."""

import numpy as np
import pytest

from uavloc.errors import InputError
from uavloc.ptz import (
    PTZCameraSim,
    PTZCommand,
    PTZLimits,
    PTZMount,
    azimuth_elevation_distance,
    success_rate,
    zoom_scale,
)
from uavloc.ptz.arena import Arena, ArenaConfig, ArenaDetector, drone_corners
from uavloc.stereo import error_3d
from uavloc.tracking import make_tracker
from uavloc.tracking.pipeline import StereoTrackingPipeline, as_boxes_scores_classes


def test_azimuth_elevation_distance_by_hand():
    mount = PTZMount.facing([1.0, 2.0, 1.0], 0.0)
    az, el, d = azimuth_elevation_distance(mount, np.array([[2.0, 3.0, 1.0 + np.sqrt(2)], [0.0, 2.0, 1.0]]))
    np.testing.assert_allclose(az, [np.pi / 4, np.pi])
    np.testing.assert_allclose(el, [np.pi / 4, 0.0], atol=1e-12)
    np.testing.assert_allclose(d, [2.0, 1.0])
    # a mount facing -y: a target straight ahead is azimuth 0
    az2, _, _ = azimuth_elevation_distance(PTZMount.facing([0, 0, 0], -np.pi / 2), np.array([0.0, -5.0, 0.0]))
    assert az2 == pytest.approx(0.0, abs=1e-12)


def test_zoom_scale_formula_and_undershoot():
    # PTZ 4 m away, camera 2 m away sees a 40x20 box in 1280x720: S = 4/2 * min(32, 36) = 64 -> UF 0.25 -> 16
    s = zoom_scale(4.0, [2.0], [(40, 20)], [(1280, 720)], undershoot=0.25, limits=(1, 100))
    assert s == pytest.approx(16.0)
    # the min over cameras; the clip to the zoom limits
    s2 = zoom_scale(
        4.0, [2.0, 4.0], [(40, 20), (40, 20)], [(1280, 720)] * 2, undershoot=0.25, limits=(1, 100)
    )
    assert s2 == pytest.approx(0.25 * 32)
    assert zoom_scale(4.0, [2.0], [(40, 20)], [(1280, 720)], undershoot=1.0, limits=(1, 30)) == 30
    with pytest.raises(InputError, match="undershoot"):
        zoom_scale(4.0, [2.0], [(40, 20)], [(1280, 720)], undershoot=1.5)


def test_simulator_latency_slew_and_zoom_limits():
    lim = PTZLimits(latency_s=0.1, pan_rate_rad_s=1.0, tilt_rate_rad_s=1.0, zoom_rate_per_s=2.0, zoom_max=5.0)
    sim = PTZCameraSim(PTZMount.facing([0, 0, 0], 0.0), limits=lim)
    sim.command(PTZCommand(0.5, -0.2, 3.0, 50.0), sent_at_s=0.0)
    sim.advance(0.1)
    assert sim.pan == 0.0  # nothing moves before the latency has passed
    sim.advance(0.3)
    assert sim.pan == pytest.approx(0.2) and sim.tilt == pytest.approx(-0.2)
    assert sim.scale == pytest.approx(1.4)
    sim.advance(5.0)
    assert sim.pan == pytest.approx(0.5) and sim.scale == pytest.approx(5.0)  # clipped to zoom_max
    # pointing at a target puts its projection at the image centre
    az, el, d = azimuth_elevation_distance(sim.mount, np.array([3.0, 1.0, 0.5]))
    sim.command(PTZCommand(float(az), float(el), float(d), 1.0), 5.0)
    sim.advance(10.0)
    uv, z = sim.project(np.array([[3.0, 1.0, 0.5]]))
    np.testing.assert_allclose(uv[0], [(sim.width - 1) / 2, (sim.height - 1) / 2], atol=1e-6)
    assert sim.sees(drone_corners(np.array([3.0, 1.0, 0.5]))[0])
    assert success_rate(np.array([1, 1, 0, 1])) == 75.0


def test_detector_output_adapter():
    class D:  # uavloc.detect.Detections-like
        boxes_xyxy, scores, classes = np.zeros((1, 4)), np.ones(1), np.zeros(1, int)

    b, s, c = as_boxes_scores_classes(D())
    assert b.shape == (1, 4)
    with pytest.raises(InputError, match="boxes, scores, classes"):
        as_boxes_scores_classes(42)


def test_arena_pipeline_end_to_end():
    arena = Arena(ArenaConfig(path="random", duration_s=8.0, seed=3))
    sim = PTZCameraSim(arena.mount)
    trackers = [make_tracker("botsort"), make_tracker("botsort")]
    pipe = StereoTrackingPipeline(
        [ArenaDetector(arena, 0), ArenaDetector(arena, 1)], arena.cameras, trackers, arena.mount
    )
    res = pipe.run((t, [k, k]) for k, t in enumerate(arena.times))
    assert len(res) == len(arena.times) and len(pipe.log) == len(res)
    hit = [r for r in res if len(r.points)]
    assert len(hit) > 0.7 * len(res)
    e = error_3d(np.array([r.points[0] for r in hit]), arena.positions[[r.index for r in hit]])
    assert np.median(e["norm"]) < 0.05
    seen = []
    for r in res:
        assert {"track_ms", "triangulate_ms", "detect_max_ms"} <= set(r.latency_ms)
        if r.command is not None and "command_dropped" not in r.latency_ms:
            assert {"e2e_ms", "command_ms"} <= set(r.latency_ms)
            sim.command(r.command, r.timestamp_s + r.latency_ms["e2e_ms"] / 1e3)
        sim.advance(r.timestamp_s)
        seen.append(sim.sees(drone_corners(arena.positions[r.index])[0]))
    assert success_rate(seen[15:]) > 80.0


def test_zoom_model_maps_scale_to_zoom_and_corrects_principal_point_drift():
    from uavloc.ptz import PTZZoomModel, command_for_target
    from uavloc.stereo.zoom import fit_zoom_curve

    z = np.linspace(0, 100, 12)
    fx = 1000 * np.exp(0.02 * z)  # scale e^2 = 7.39 at full zoom
    cx = 959.5 + 0.3 * z  # principal point drifts right with zoom
    model = PTZZoomModel(fit_zoom_curve(z, fx), 1920, 1080, cx=fit_zoom_curve(z, cx))
    assert model.zoom_for_scale(np.exp(1.0)) == pytest.approx(50.0, abs=0.1)
    assert model.zoom_for_scale(100.0) == pytest.approx(100.0)  # clipped to the calibrated range
    d_pan, d_tilt = model.pointing_correction(50.0)
    assert d_pan == pytest.approx(-np.arctan2(15.0, 1000 * np.e), rel=1e-3) and d_tilt == pytest.approx(
        0.0, abs=1e-6
    )
    mount = PTZMount.facing([0, 0, 0], 0.0)
    X = np.array([4.0, 0.0, 0.0])
    plain = command_for_target(
        mount, X, [np.array([0, -2.0, 0])], [(20, 20)], [(1920, 1080)], 0.4, limits=(1, 7)
    )
    corr = command_for_target(mount, X, [np.array([0, -2.0, 0])], [(20, 20)], [(1920, 1080)], 0.4, limits=(1, 7),
                              zoom_model=model)  # fmt: skip
    assert plain.zoom_value is None and corr.zoom_value == pytest.approx(
        model.zoom_for_scale(corr.zoom_scale)
    )
    assert corr.pan_rad < plain.pan_rad  # turned right to cancel the drift


def test_pipeline_overlaps_detection_with_tracking_and_command_output():
    """Slow detectors (20 ms) and a slow PTZ sender (30 ms): pipelined wall time ~ N * 30 ms, sequential ~ N * 70 ms."""
    import time

    arena = Arena(ArenaConfig(duration_s=2.0, seed=0))

    class Slow(ArenaDetector):
        def detect(self, image):
            time.sleep(0.02)
            return super().detect(image)

    sent = []
    pipe = StereoTrackingPipeline(
        [Slow(arena, 0), Slow(arena, 1)], arena.cameras, [make_tracker("bytetrack"), make_tracker("bytetrack")],
        arena.mount, send=lambda c: (time.sleep(0.03), sent.append(c)),
    )  # fmt: skip
    n = len(arena.times)
    t0 = time.perf_counter()
    res = pipe.run((t, [k, k]) for k, t in enumerate(arena.times))
    wall = time.perf_counter() - t0
    commands = [r for r in res if r.command is not None]
    assert len(commands) > 0.6 * n
    # the sender (30 ms) is slower than detection (20 ms): stale commands are dropped, never queued behind
    delivered = [r for r in commands if "e2e_ms" in r.latency_ms]
    assert len(sent) == len(delivered) and len(delivered) + sum(
        "command_dropped" in r.latency_ms for r in commands
    ) == len(commands)
    assert max(r.latency_ms["e2e_ms"] for r in delivered) < 150.0
    assert commands[-1] in delivered  # the newest command always goes out
    assert wall < n * 0.05  # sequential would need >= n * (0.02 + 0.03) even with parallel cameras
    assert np.median([r.latency_ms["detect_max_ms"] for r in res]) >= 19.0
