"""A PiLoT model's acceptance threshold from evaluated flights: the threshold rule against a brute-force
reference, the frames.csv reader, the metadata the runtime then reads, and the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavloc.cli import main
from uavloc.errors import DataError, InputError, ModelFileError
from uavloc.localization.cost_calibration import (
    CostSamples,
    acceptance_threshold,
    calibrate_acceptance,
    false_accept_threshold,
    read_flight_costs,
    write_max_cost,
)
from uavloc.localization.localizer import LocalizerConfig
from uavloc.model import read_metadata


def _brute_force(cost: np.ndarray, good: np.ndarray, precision: float) -> float:
    best = 0.0
    for t in np.unique(cost):
        keep = cost <= t
        if good[keep].mean() >= precision:
            best = max(best, float(t))
    return best


@pytest.mark.parametrize("seed", range(5))
def test_threshold_is_the_largest_cost_meeting_the_precision(seed):
    rng = np.random.default_rng(seed)
    n = 400
    good = rng.random(n) < 0.8
    cost = np.where(good, rng.gamma(2.0, 0.05, n), rng.gamma(6.0, 0.05, n)).round(3)  # rounding: ties
    for precision in (0.8, 0.9, 0.95, 0.99):
        assert acceptance_threshold(cost, good, precision) == pytest.approx(
            _brute_force(cost, good, precision)
        )


def _brute_force_false_accept(cost: np.ndarray, good: np.ndarray, rate: float) -> float:
    best = 0.0
    for t in np.unique(cost):
        if np.sum(cost[~good] <= t) <= rate * np.sum(~good) + 1e-9:
            best = max(best, float(t))
    return best


@pytest.mark.parametrize("seed", range(5))
def test_false_accept_threshold_lets_through_at_most_the_rate(seed):
    rng = np.random.default_rng(seed)
    n = 400
    good = rng.random(n) < 0.8
    cost = np.where(good, rng.gamma(2.0, 0.05, n), rng.gamma(6.0, 0.05, n)).round(3)
    for rate in (0.0, 0.01, 0.05, 0.2):
        t = false_accept_threshold(cost, good, rate)
        assert t == pytest.approx(_brute_force_false_accept(cost, good, rate))
        assert np.mean(cost[~good] <= t) <= rate + 1e-12
    assert false_accept_threshold(np.array([0.1, 0.2]), np.array([True, True]), 0.05) == 0.2  # nothing wrong
    with pytest.raises(InputError, match="rate"):
        false_accept_threshold(cost, good, 1.0)


def test_threshold_edge_cases():
    assert acceptance_threshold(np.array([0.1, 0.2]), np.array([False, True]), 0.9) == 0.0  # accept nothing
    assert acceptance_threshold(np.array([0.3, 0.1]), np.array([True, True]), 1.0) == 0.3
    # a right and a wrong frame of equal cost are accepted or rejected together
    assert acceptance_threshold(np.array([0.1, 0.2, 0.2]), np.array([True, True, False]), 0.7) == 0.1
    with pytest.raises(InputError, match="precision"):
        acceptance_threshold(np.array([0.1]), np.array([True]), 0.0)
    with pytest.raises(InputError, match="equal-length"):
        acceptance_threshold(np.array([0.1, 0.2]), np.array([True]), 0.9)


def _write_flight(folder: Path, costs, errors_m, errors_deg, truth: bool = True, agreement=None) -> None:
    folder.mkdir(parents=True)
    head = "name,accepted,cost" + (",error_translation_m,error_rotation_deg" if truth else "")
    lines = [head + (",agreement" if agreement is not None else "")]
    for i, (c, em, ed) in enumerate(zip(costs, errors_m, errors_deg)):
        line = f"{i:05d}.png,1,{c}" + (f",{em},{ed}" if truth else "")
        lines.append(line + (f",{agreement[i]}" if agreement is not None else ""))
    (folder / "frames.csv").write_text("\n".join(lines) + "\n")


def test_flight_costs_are_read_from_evaluate_folders(tmp_path):
    _write_flight(tmp_path / "run" / "seq_a", [0.1, 0.2, "inf"], [1.0, 7.0, 0.5], [0.5, 0.5, 0.1])
    _write_flight(tmp_path / "run" / "seq_b", [0.3], [4.0], [6.0])
    samples = read_flight_costs([tmp_path / "run"], good_m=5.0, good_deg=5.0)
    assert samples.sequences == 2
    np.testing.assert_array_equal(np.sort(samples.cost), [0.1, 0.2, 0.3])  # the unsolved frame is skipped
    assert dict(zip(samples.cost.tolist(), samples.good.tolist())) == {0.1: True, 0.2: False, 0.3: False}
    _write_flight(tmp_path / "blind" / "seq", [0.1], [0], [0], truth=False)
    with pytest.raises(DataError, match="no error columns"):
        read_flight_costs([tmp_path / "blind"])
    with pytest.raises(DataError, match="no frames.csv"):
        read_flight_costs([tmp_path / "empty_missing"])


def test_the_solvers_own_error_judges_a_rejected_frame(tmp_path):
    folder = tmp_path / "run" / "seq"
    folder.mkdir(parents=True)
    # frame 1 was rejected: its row pose (the prediction) is 9 m off, but the solve was right
    (folder / "frames.csv").write_text(
        "name,accepted,cost,error_translation_m,error_rotation_deg,solve_error_translation_m,solve_error_rotation_deg\n"
        "00000.png,1,0.1,1.0,0.5,1.0,0.5\n00001.png,0,0.5,9.0,0.5,2.0,0.5\n00002.png,0,0.6,9.0,0.5,,\n"
    )
    samples = read_flight_costs([tmp_path / "run"])
    assert samples.cost.tolist() == [0.1, 0.5]  # nothing solved in frame 2
    assert samples.good.tolist() == [True, True]


def test_written_threshold_is_what_the_runtime_uses(pilot_onnx, tmp_path):
    before = read_metadata(pilot_onnx)
    assert LocalizerConfig.from_model(before.preprocessing).max_cost == LocalizerConfig.max_cost
    out = write_max_cost(pilot_onnx, tmp_path / "cal.onnx", 0.123, {"precision": 0.95}, 0.2, min_agreement=3)
    after = read_metadata(out)
    config = LocalizerConfig.from_model(after.preprocessing)
    assert config.max_cost == pytest.approx(0.123) and config.min_agreement == 3
    assert config.agreed_max_cost == pytest.approx(0.2)
    assert after.preprocessing["cost_calibration"] == {"precision": 0.95}
    written = ("max_cost", "agreed_max_cost", "min_agreement", "cost_calibration")
    assert {k: v for k, v in after.preprocessing.items() if k not in written} == before.preprocessing
    assert after.family == before.family and after.outputs == before.outputs
    assert not list(tmp_path.glob(".*.tmp"))  # the temp file was renamed, not left behind
    with pytest.raises(InputError, match="finite"):
        write_max_cost(pilot_onnx, tmp_path / "bad.onnx", float("nan"), {})
    with pytest.raises(InputError, match="min_agreement"):
        write_max_cost(pilot_onnx, tmp_path / "bad.onnx", 0.1, {}, 0.2, min_agreement=0)
    assert not (tmp_path / "bad.onnx").exists()


def test_other_families_are_refused(pilot_onnx, tmp_path):
    import onnx

    proto = onnx.load(str(pilot_onnx))
    for prop in proto.metadata_props:
        if prop.key == "uavloc.family":
            prop.value = "yolo"
    onnx.save(proto, str(tmp_path / "det.onnx"))
    with pytest.raises(ModelFileError, match="'yolo' model"):
        write_max_cost(tmp_path / "det.onnx", tmp_path / "out.onnx", 0.2, {})


def test_cli_prints_the_table_and_writes_the_model(pilot_onnx, tmp_path, capsys):
    rng = np.random.default_rng(0)
    good = rng.random(200) < 0.7
    cost = np.where(good, rng.uniform(0.0, 0.2, 200), rng.uniform(0.1, 0.5, 200))
    err = np.where(good, 1.0, 20.0)
    _write_flight(tmp_path / "run" / "seq", cost.tolist(), err.tolist(), err.tolist())
    out = tmp_path / "cal.onnx"
    assert main(["calibrate-cost", "--model", str(pilot_onnx), "--runs", str(tmp_path / "run"),
                 "--precision", "0.9", "--out", str(out)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    want = acceptance_threshold(cost, good, 0.9)
    assert f"{want:.4f}" in text and "| max_cost |" in text
    assert LocalizerConfig.from_model(read_metadata(out).preprocessing).max_cost == pytest.approx(want)
    assert main(["calibrate-cost", "--model", str(pilot_onnx), "--runs", str(tmp_path / "run")]) == 0
    text = capsys.readouterr().out  # default rule: precision 0.95; nothing written without --out
    assert f"{acceptance_threshold(cost, good, 0.95):.4f}" in text and "'precision': 0.95" in text
    assert main(["calibrate-cost", "--model", str(pilot_onnx), "--runs", str(tmp_path / "run"),
                 "--false-accept", "0.05"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert f"{false_accept_threshold(cost, good, 0.05):.4f}" in text and "false_accept" in text


@pytest.mark.parametrize("seed", range(4))
def test_agreement_rule_accepts_the_most_right_frames_at_the_precision(seed):
    rng = np.random.default_rng(seed)
    n = 200
    good = rng.random(n) < 0.6
    agreement = np.where(good, rng.integers(1, 5, n), rng.integers(1, 3, n))  # wrong: rarely 3-4 agree
    cost = np.round(np.where(good, rng.uniform(0.0, 0.4, n), rng.uniform(0.1, 0.5, n)), 2)
    found = calibrate_acceptance(CostSamples(cost, good, 1, agreement), 0.95)
    t_alone = acceptance_threshold(cost, good, 0.95)
    best = int(((cost <= t_alone) & good).sum())  # the cost alone, and by brute force every rule
    for a in (2, 3, 4):  # cost <= t1 or (agreement >= a and cost <= t2), lone answers held to 95 %
        for t1 in np.r_[0.0, np.unique(cost[cost <= t_alone])]:
            lone = (cost <= t1) & (agreement < a)
            if lone.any() and good[lone].mean() < 0.95:
                continue
            for t2 in np.unique(cost):
                acc = (cost <= t1) | ((agreement >= a) & (cost <= t2))
                if acc.any() and good[acc].mean() >= 0.95:
                    best = max(best, int((acc & good).sum()))
    assert found.right_accepted == best
    acc = (cost <= found.max_cost) | ((agreement >= found.min_agreement) & (cost <= found.agreed_max_cost))
    assert found.accepted == acc.sum() and int((acc & good).sum()) == best and good[acc].mean() >= 0.95
    lone = (cost <= found.max_cost) & (agreement < found.min_agreement)
    assert not lone.any() or good[lone].mean() >= 0.95
    alone = calibrate_acceptance(CostSamples(cost, good, 1, None), 0.95)  # agreement not recorded
    assert alone.agreed_max_cost == 0.0 and alone.max_cost == t_alone


def test_cli_chooses_min_agreement_from_the_runs(pilot_onnx, tmp_path, capsys):
    rng = np.random.default_rng(1)
    good = rng.random(300) < 0.6
    agreement = np.where(good, 4, rng.integers(1, 3, 300))
    cost = np.where(good, rng.uniform(0.0, 0.4, 300), rng.uniform(0.1, 0.5, 300))
    err = np.where(good, 1.0, 20.0)
    _write_flight(
        tmp_path / "run" / "seq", cost.tolist(), err.tolist(), err.tolist(), agreement=agreement.tolist()
    )
    out = tmp_path / "cal.onnx"
    assert (
        main(
            ["calibrate-cost", "--model", str(pilot_onnx), "--runs", str(tmp_path / "run"), "--out", str(out)]
        )
        == 0
    )
    assert f"| 4 | {good.sum()} | 1.000 |" in capsys.readouterr().out  # per agreement count: every 4 right
    config = LocalizerConfig.from_model(read_metadata(out).preprocessing)
    assert config.max_cost < 0.2 and config.min_agreement >= 3  # agreement separates: every right frame in
    assert config.agreed_max_cost == pytest.approx(cost[good].max())
    assert main(["calibrate-cost", "--model", str(pilot_onnx), "--runs", str(tmp_path / "run"),
                 "--min-agreement", "off"]) == 0  # fmt: skip
    assert "no agreement rule" in capsys.readouterr().out
    bad = [
        "calibrate-cost",
        "--model",
        str(pilot_onnx),
        "--runs",
        str(tmp_path / "run"),
        "--min-agreement",
        "x",
    ]
    assert main(bad) == 2
    assert "--min-agreement 'x'" in capsys.readouterr().err
