"""Synthetic aerial targets: exact labels, sizes in range, determinism, split by sequence."""

from __future__ import annotations

import numpy as np

from datasets.detect.yolo_format import read_yolo
from datasets.synth.aerial_targets import (
    CLASS_NAMES,
    AerialTargetsConfig,
    compose_frame,
    render_target,
    write_aerial_targets,
)


def test_labels_are_the_tight_box_of_the_blended_target():
    rng = np.random.default_rng(0)
    background = np.full((60, 80, 3), 0.5, np.float32)
    target = {
        "kind": "airplane",
        "x": 40,
        "y": 30,
        "length": 14,
        "angle": 10,
        "blur": 0,
        "blur_dir": 0,
        "colour": (1, 1, 1),
        "opacity": 1.0,
    }
    image, boxes, classes = compose_frame(background, [target], np.random.default_rng(0), ir=False)
    assert classes.tolist() == [CLASS_NAMES.index("airplane")] and len(boxes) == 1
    x1, y1, x2, y2 = boxes[0].astype(int)
    changed = np.abs(image.astype(int) - 128).max(2) > 30  # well above the sensor noise
    ys, xs = np.nonzero(changed)
    assert xs.min() >= x1 and xs.max() < x2 and ys.min() >= y1 and ys.max() < y2
    assert 10 <= max(x2 - x1, y2 - y1) <= 16
    del rng


def test_motion_blur_stretches_the_target():
    rng = np.random.default_rng(1)
    sharp = render_target("drone", 10, 0, 0, 0, rng)
    blurred = render_target("drone", 10, 0, 6, 0, np.random.default_rng(1))
    assert (blurred > 0.1).sum(1).max() >= (sharp > 0.1).sum(1).max()


def test_generator_is_deterministic_and_splits_by_sequence(tmp_path, tiny_detect_synth_root):
    config = AerialTargetsConfig(
        sequences=12, frames_per_sequence=2, width=96, height=80, terrain_frames=0, size_px=(4, 20)
    )
    again = write_aerial_targets(tmp_path / "again", config)
    a, b = read_yolo(tiny_detect_synth_root), read_yolo(again)
    assert len(a) == 24 and all(np.array_equal(x.boxes, y.boxes) for x, y in zip(a.records, b.records))
    assert a.records[0].image.read_bytes() == b.records[0].image.read_bytes()
    groups = {s: {a.records[i].group for i in idx} for s, idx in a.splits.items()}
    assert not (groups["train"] & groups["test"]) and not (groups["train"] & groups["val"])
    sides = np.concatenate(
        [np.maximum(r.boxes[:, 2] - r.boxes[:, 0], r.boxes[:, 3] - r.boxes[:, 1]) for r in a.records]
    )
    assert sides.min() >= 2 and sides.max() <= 30
