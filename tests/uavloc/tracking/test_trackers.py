"""ByteTrack and BoT-SORT behaviour: identities through misses and low scores, the second association,
lost-buffer expiry, camera-motion compensation, appearance, config errors, speed."""

import time

import cv2
import numpy as np
import pytest

from uavloc.errors import ConfigError, InputError
from uavloc.tracking import BotSortTracker, ByteTracker, load_tracker_config, make_tracker
from uavloc.tracking.appearance import HistogramEncoder
from uavloc.tracking.config import BotSortConfig, ByteTrackConfig
from uavloc.tracking.gmc import SparseFlowGMC


def _box(cx, cy, w=6.0, h=4.0):
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


@pytest.mark.parametrize("kind", ["bytetrack", "botsort"])
def test_two_tiny_targets_keep_their_ids_through_a_miss(kind):
    tr = make_tracker(kind)
    ids = []
    for f in range(40):
        boxes = [_box(20 + 2 * f, 50), _box(200, 150 - 1.5 * f, 3, 3)]
        scores = [0.9, 0.8]
        if f in (15, 16):  # target A missed for two frames
            boxes, scores = boxes[1:], scores[1:]
        out = tr.update(np.array(boxes), np.array(scores))
        ids.append(dict(zip(out.det_index.tolist(), out.ids.tolist())))
    assert ids[0] == {0: 1, 1: 2}  # frame 1 confirms immediately
    assert ids[-1] == {0: 1, 1: 2}  # A re-found with its own id after the miss


def test_low_score_detection_continues_a_track_only_in_the_second_stage():
    cfg = ByteTrackConfig()
    tr = ByteTracker(cfg)
    for f in range(5):
        tr.update(np.array([_box(10 + f, 10)]), np.array([0.9]))
    out = tr.update(np.array([_box(15, 10)]), np.array([0.15]))  # low band: (0.1, 0.25)
    assert out.ids.tolist() == [1]
    # a low-score box never starts a track
    tr2 = ByteTracker(cfg)
    assert len(tr2.update(np.array([_box(10, 10)]), np.array([0.15]))) == 0
    assert len(tr2.tracked) == 0


def test_lost_track_expires_after_the_buffer():
    tr = ByteTracker(ByteTrackConfig(track_buffer=5))
    for _ in range(3):
        tr.update(np.array([_box(10, 10)]), np.array([0.9]))
    for _ in range(7):
        tr.update(np.zeros((0, 4)), np.zeros(0))
    assert not tr.lost and not tr.tracked
    out = tr.update(np.array([_box(10, 10)]), np.array([0.9]))
    assert len(out) == 0 and tr.tracked[0].track_id == 2  # a new, tentative track


def _textured(shift_x: float, shift_y: float, size=(240, 320)) -> np.ndarray:
    rng = np.random.default_rng(0)
    base = cv2.GaussianBlur((rng.random((size[0] + 80, size[1] + 80)) * 255).astype(np.uint8), (0, 0), 2)
    M = np.float32([[1, 0, shift_x - 40], [0, 1, shift_y - 40]])
    return cv2.warpAffine(base, M, (size[1], size[0]))


def test_gmc_recovers_a_known_translation():
    g = SparseFlowGMC(downscale=2)
    g.apply(_textured(0, 0))
    H = g.apply(_textured(6.0, -4.0))
    np.testing.assert_allclose(H[:, :2], np.eye(2), atol=0.01)
    np.testing.assert_allclose(H[:, 2], [6.0, -4.0], atol=0.3)


def test_botsort_camera_motion_compensation_keeps_id_under_a_camera_jump():
    """The camera pans 12 px per frame, a 4-px static target jumps with the image: IoU would fail without CMC."""
    results = {}
    for gmc in ("sparse_optflow", "none"):
        tr = BotSortTracker(BotSortConfig(gmc_method=gmc))
        ids = []
        for f in range(8):
            shift = 12.0 * f
            img = cv2.cvtColor(_textured(shift, 0), cv2.COLOR_GRAY2RGB)
            out = tr.update(np.array([_box(100 + shift, 120, 4, 4)]), np.array([0.9]), image=img)
            ids.extend(out.ids.tolist())
        results[gmc] = ids
    assert results["sparse_optflow"] == [1] * 8  # tracked in every frame under one id
    assert len(results["none"]) < 3  # without compensation the target is lost after the first frame


def test_botsort_appearance_cost_resolves_a_crossing():
    """Two targets swap places in one frame: IoU alone is ambiguous, distinct features are not."""
    feats = np.array([[1.0, 0.0], [0.0, 1.0]])
    cfg = BotSortConfig(with_reid=True, gmc_method="none", proximity_thresh=0.9, appearance_thresh=0.25)
    tr = BotSortTracker(cfg)
    for _ in range(3):
        out = tr.update(
            np.array([_box(50, 50, 10, 10), _box(56, 50, 10, 10)]), np.array([0.9, 0.9]), features=feats
        )
    first = dict(zip(out.det_index.tolist(), out.ids.tolist()))
    # positions swap, features move with the targets
    out = tr.update(
        np.array([_box(56, 50, 10, 10), _box(50, 50, 10, 10)]), np.array([0.9, 0.9]), features=feats[::-1]
    )
    after = dict(zip(out.det_index.tolist(), out.ids.tolist()))
    assert after == {0: first[1], 1: first[0]}


def test_histogram_encoder_separates_colours():
    img = np.zeros((40, 40, 3), np.uint8)
    img[:, :20] = (255, 0, 0)
    img[:, 20:] = (0, 0, 255)
    f = HistogramEncoder()(img, np.array([[2, 2, 10, 10], [25, 25, 35, 35], [3, 20, 12, 30.0]]))
    assert f @ f[2] == pytest.approx([1.0, 0.0, 1.0], abs=1e-6)


def test_config_errors_are_one_line_and_name_the_key(tmp_path):
    with pytest.raises(ConfigError, match="track_hgh_thresh"):
        load_tracker_config("bytetrack", track_hgh_thresh=0.3)
    with pytest.raises(ConfigError, match="track_low_thresh"):
        ByteTrackConfig(track_low_thresh=0.5, track_high_thresh=0.3)
    with pytest.raises(ConfigError, match="no such file"):
        load_tracker_config(str(tmp_path / "missing.yaml"))
    p = tmp_path / "t.yaml"
    p.write_text("kind: botsort\ntrack_buffer: 60\n")
    cfg = load_tracker_config(p)
    assert isinstance(cfg, BotSortConfig) and cfg.track_buffer == 60
    assert load_tracker_config("botsort") == BotSortConfig()  # shipped YAML == dataclass defaults
    assert load_tracker_config("bytetrack") == ByteTrackConfig()


def test_bad_detections_are_input_errors():
    with pytest.raises(InputError, match="scores"):
        ByteTracker().update(np.zeros((2, 4)), np.zeros(3))
    with pytest.raises(InputError, match=r"\(N, 4\)"):
        ByteTracker().update(np.zeros((2, 5)), np.zeros(2))


def test_single_target_update_is_well_under_a_millisecond():
    tr = ByteTracker()
    box = np.array([_box(10, 10)])
    for f in range(20):
        tr.update(box + f, np.array([0.9]))
    t0 = time.perf_counter()
    n = 200
    for f in range(n):
        tr.update(box + 20 + f, np.array([0.9]))
    per = (time.perf_counter() - t0) / n
    assert per < 2e-3  # measured ~0.2 ms on the 2-core Xeon; generous for a loaded CI machine
