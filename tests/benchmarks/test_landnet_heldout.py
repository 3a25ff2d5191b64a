"""Seed means and win counts of benchmarks/landnet_heldout.py against numpy on hand-made result rows."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.landnet_heldout import group_means, parse_groups, win_counts
from uavloc.landing.metrics import COLUMNS


def _row(rng: np.random.Generator) -> dict[str, float]:
    return {k: float(v) for k, v in zip(COLUMNS, rng.uniform(0.1, 30.0, len(COLUMNS)))}


def test_group_means_match_numpy_and_skip_missing_members():
    rng = np.random.default_rng(0)
    results = {f"LandNet s{i}": _row(rng) for i in range(3)} | {"PoseNet s0": _row(rng)}
    groups = {"LandNet": ["LandNet s0", "LandNet s1", "LandNet s2"], "PoseNet": ["PoseNet s0", "PoseNet s1"]}
    means = group_means(results, groups)
    assert list(means) == ["LandNet, mean of 3", "PoseNet, mean of 1"]
    for k in COLUMNS:
        expected = np.mean([results[f"LandNet s{i}"][k] for i in range(3)])
        assert means["LandNet, mean of 3"][k] == pytest.approx(expected, rel=1e-12)
        assert means["PoseNet, mean of 1"][k] == results["PoseNet s0"][k]
    assert group_means(results, {"none": ["absent"]}) == {}


def test_parse_groups_names_a_wrong_label_or_form():
    labels = ["LandNet s0", "LandNet s1"]
    assert parse_groups(["LandNet=LandNet s0, LandNet s1"], labels) == {"LandNet": labels}
    with pytest.raises(SystemExit, match="'LandNet s9' is not a run label"):
        parse_groups(["LandNet=LandNet s0,LandNet s9"], labels)
    with pytest.raises(SystemExit, match="write NAME=LABEL"):
        parse_groups(["LandNet"], labels)


def test_parse_groups_takes_labels_that_hold_commas():
    labels = ["LandNet, seed 0", "LandNet, seed 0, last", "LandNet, seed 1, last"]
    groups = parse_groups(
        ["last=LandNet, seed 0, last,LandNet, seed 1, last", "best=LandNet, seed 0"], labels
    )
    assert groups == {"last": ["LandNet, seed 0, last", "LandNet, seed 1, last"], "best": ["LandNet, seed 0"]}


def test_win_counts_count_lower_values_on_common_approaches():
    per_approach = {
        "a": {"x1": {"dx_m": 1.0}, "x2": {"dx_m": 5.0}, "x3": {"dx_m": 2.0}},
        "b": {"x1": {"dx_m": 2.0}, "x2": {"dx_m": 4.0}},
    }
    rows = win_counts(per_approach, ["a", "b"], ["x1", "x2", "x3"], "dx_m")
    assert rows == [["a", "-", "1/2"], ["b", "1/2", "-"]]
