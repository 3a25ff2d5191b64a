"""Descriptor reuse across frames: which segments keep a recent descriptor, and that the rest are fresh."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uavloc.errors import ConfigError
from uavloc.navigation.config import load_navigation_config
from uavloc.navigation.descriptor_reuse import (
    DescriptorReuseConfig,
    ReusingDescriber,
    box_iou,
    segment_boxes,
)
from uavloc.navigation.maps import FrameSegments

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
ON = DescriptorReuseConfig(enabled=True)


class CountingDescriber:
    """Descriptor = (mean point, count): changes with any change of the segment; counts its calls."""

    def __init__(self):
        self.described = 0

    def __call__(self, segments):
        self.described += len(segments)
        return np.array([[*s.mean(0), len(s)] for s in segments], dtype=np.float32).reshape(-1, 4)


def _box_segment(x: float, y: float, z: float, size: float, n: int, rng) -> np.ndarray:
    """Points of a flat square patch at depth z (camera frame)."""
    return np.c_[rng.uniform(x, x + size, (n, 2)) + [0.0, y - x], np.full(n, z)]


def _frame(t: float, shift_m: float = 0.0, labels=(0, 1), n=(400, 300), rng_seed=0) -> FrameSegments:
    rng = np.random.default_rng(rng_seed)
    segs = [
        _box_segment(-1.0 + shift_m, -0.5, 3.0, 0.8, n[0], rng),
        _box_segment(0.4 + shift_m, 0.1, 4.0, 1.0, n[1], rng),
    ]
    return FrameSegments.from_list(t, segs, list(labels), np.zeros((2, 2)))


def test_segment_boxes_equal_opencv_projection_extremes():
    frame = _frame(0.0)
    boxes = segment_boxes(frame, K)
    for s in range(len(frame)):
        uv, _ = cv2.projectPoints(frame.segment(s), np.zeros(3), np.zeros(3), K, None)
        uv = uv.reshape(-1, 2)
        np.testing.assert_allclose(boxes[s], [*uv.min(0), *uv.max(0)], atol=1e-9)


def test_box_iou_against_hand_values():
    a = np.array([[0.0, 0.0, 2.0, 2.0]])
    b = np.array([[1.0, 1.0, 3.0, 3.0], [5.0, 5.0, 6.0, 6.0], [0.0, 0.0, 2.0, 2.0]])
    np.testing.assert_allclose(box_iou(a, b), [[1.0 / 7.0, 0.0, 1.0]])


def test_an_unchanged_view_reuses_and_a_moved_one_is_described_again():
    counter = CountingDescriber()
    reuse = ReusingDescriber(counter, K, ON)
    first = reuse(_frame(0.0))
    assert counter.described == 2
    again = reuse(_frame(1 / 30, shift_m=0.01, rng_seed=1))  # 1 cm: boxes overlap > 0.9
    assert counter.described == 2 and reuse.reused == 2
    np.testing.assert_array_equal(again, first)
    moved = reuse(_frame(2 / 30, shift_m=0.6, rng_seed=2))  # far: described afresh, exactly as without reuse
    assert counter.described == 4
    np.testing.assert_allclose(moved, CountingDescriber()(_frame(2 / 30, 0.6, rng_seed=2).segments()))


def test_label_count_and_age_each_force_a_fresh_descriptor():
    counter = CountingDescriber()
    reuse = ReusingDescriber(
        counter, K, DescriptorReuseConfig(enabled=True, max_age_s=0.1, max_count_ratio=1.25)
    )
    reuse(_frame(0.0))
    reuse(_frame(0.03, labels=(0, 2), rng_seed=1))  # the second segment's label changed
    assert counter.described == 3
    reuse(_frame(0.06, n=(400, 600), rng_seed=2))  # the second segment doubled its points
    assert counter.described == 4
    # the first segment's descriptor dates from t = 0: at t = 0.12 it is too old
    reuse(_frame(0.12, n=(400, 600), rng_seed=3))
    assert counter.described == 5 and reuse.reused == 3  # the second (born 0.06) is still young


def test_reuse_is_one_to_one():
    counter = CountingDescriber()
    reuse = ReusingDescriber(counter, K, ON)
    rng = np.random.default_rng(0)
    patch = _box_segment(-0.5, -0.5, 3.0, 1.0, 400, rng)
    reuse(FrameSegments.from_list(0.0, [patch], [0], np.zeros((1, 2))))
    twins = FrameSegments.from_list(0.03, [patch + 1e-3, patch - 1e-3], [0, 0], np.zeros((2, 2)))
    out = reuse(twins)
    assert counter.described == 2 and reuse.reused == 1
    assert not np.array_equal(out[0], out[1])


def test_disabled_or_time_going_back_describes_everything():
    counter = CountingDescriber()
    off = ReusingDescriber(counter, K, DescriptorReuseConfig(enabled=False))
    off(_frame(0.0))
    off(_frame(0.03, rng_seed=1))
    assert counter.described == 4 and off.reused == 0
    counter = CountingDescriber()
    on = ReusingDescriber(counter, K, ON)
    on(_frame(1.0))
    on(_frame(0.5, rng_seed=1))  # a new replay
    assert counter.described == 4


def test_empty_frames_keep_the_descriptor_size():
    reuse = ReusingDescriber(CountingDescriber(), K, ON)
    empty = FrameSegments.from_list(0.0, [], [], np.zeros((0, 2)))
    assert reuse(empty).shape == (0, 4)
    reuse(_frame(0.03))
    assert reuse(FrameSegments.from_list(0.06, [], [], np.zeros((0, 2)))).shape == (0, 4)


def test_config_keys_and_bad_values():
    assert not load_navigation_config().descriptor_reuse.enabled  # opt-in
    cfg = load_navigation_config(
        overrides={"descriptor_reuse.max_age_s": 0.5, "descriptor_reuse.enabled": True}
    )
    assert cfg.descriptor_reuse.max_age_s == 0.5 and cfg.descriptor_reuse.enabled
    with pytest.raises(ConfigError, match="min_box_iou"):
        load_navigation_config(overrides={"descriptor_reuse.min_box_iou": 0.0})
    with pytest.raises(ConfigError, match="max_count_ratio"):
        DescriptorReuseConfig(max_count_ratio=0.5)
