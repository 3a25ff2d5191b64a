"""`world` generation: byte-identical reruns, shards = unsharded, resume after a kill, CLI, approach, preview."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from datasets.geoloc.writer import SequenceWriter
from datasets.synth.generate import groups, run_world, synthcity6_test
from tests.conftest import run_module
from uavloc.sequence.reader import Sequence, find_sequences

from .helpers import TINY_WORLD, tiny_job


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generated_sequences_are_complete_and_consistent(tiny_world_out):
    seqs = find_sequences(tiny_world_out)
    assert {s.name.rsplit("_", 1)[1] for s in seqs} == {"sunny", "fog"}
    a, b = (Sequence.open(s) for s in seqs)
    assert len(a) == 4 and np.allclose(a.T_cw, b.T_cw)  # one trajectory, two conditions
    assert a.manifest["region"] == "swiss_midland" and a.manifest["altitude_m"] == 120.0
    assert np.allclose(np.diff(a.timestamps), 1 / 30, atol=2e-6)  # written with 1 us resolution
    d = a.depth(0)
    assert d.dtype == np.float32 and (d > 0).mean() > 0.5
    assert not np.array_equal(a.image(0), b.image(0))
    assert (tiny_world_out / "maps" / "swiss_midland" / "world.json").is_file()


def test_same_seed_gives_byte_identical_files(tiny_world_out, tmp_path):
    out = tmp_path / "again"
    run_world(tiny_job(out), log=lambda *a: None)
    assert _files(out) == _files(tiny_world_out)


def test_shards_are_disjoint_and_together_equal_the_full_run(tmp_path):
    kw = dict(altitudes_m=(110.0, 150.0), conditions=("sunny",), frames=2)
    full, parts = tmp_path / "full", tmp_path / "parts"
    run_world(tiny_job(full, **kw), log=lambda *a: None)
    r0 = run_world(tiny_job(parts, **kw), (0, 2), log=lambda *a: None)
    r1 = run_world(tiny_job(parts, **kw), (1, 2), log=lambda *a: None)
    assert r0["groups"] == r1["groups"] == 1
    assert {r["group"] for r in r0["results"]}.isdisjoint({r["group"] for r in r1["results"]})
    assert _files(parts) == _files(full)


def test_an_interrupted_run_resumes_without_duplicates_or_corruption(tiny_world_out, tmp_path, monkeypatch):
    out = tmp_path / "killed"
    calls = {"n": 0}
    original = SequenceWriter.write_frame

    def dying(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 5:  # the 5th frame write dies half-way: depth written, no sidecar/image
            from uavloc.io_atomic import write_bytes_atomic

            write_bytes_atomic(self._paths(a[0])["depth"], b"partial")
            raise KeyboardInterrupt("killed")
        return original(self, *a, **kw)

    monkeypatch.setattr(SequenceWriter, "write_frame", dying)
    with pytest.raises(KeyboardInterrupt):
        run_world(tiny_job(out), log=lambda *a: None)
    monkeypatch.setattr(SequenceWriter, "write_frame", original)
    seq = next((out / "sequences").iterdir())
    assert not (seq / "poses.txt").exists()  # not finalised
    from uavloc.errors import DataError

    with pytest.raises(DataError, match="incomplete"):
        Sequence.open(seq)
    assert not list(out.rglob("*.tmp"))  # atomic writes leave no temporary files
    run_world(tiny_job(out), log=lambda *a: None)
    assert _files(out) == _files(tiny_world_out)


def test_cli_world_and_errors(tmp_path):
    out = tmp_path / "cli"
    args = ["world", "--out", str(out), "--regions", "jutland", "--conditions", "cloudy", "--altitudes", "150",
            "--frames", "2", "--width", "64", "--height", "48", "--map-size", "384", "--dsm-res", "4",
            "--ortho-res", "1", "--vehicles", "1", "--people", "0"]  # fmt: skip
    r = run_module("datasets.synth", *args)
    assert r.returncode == 0, r.stderr
    assert "1 frames rendered" not in r.stdout and "2 frames rendered" in r.stdout
    assert len(find_sequences(out)) == 1
    bad = run_module("datasets.synth", "world", "--out", str(out), "--conditions", "hail", "--frames", "1")
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "hail" in bad.stderr
    bad = run_module("datasets.synth", "world", "--out", str(out), "--altitudes", "2000", "--frames", "1")
    assert bad.returncode == 2 and "100..800" in bad.stderr
    bad = run_module("datasets.synth", "world", "--out", str(out), "--regions", "atlantis", "--frames", "1")
    assert bad.returncode == 2 and "unknown region" in bad.stderr


def test_synthcity6_preset_is_6_regions_5_conditions_2_altitudes(tmp_path):
    job = synthcity6_test(str(tmp_path))
    gs = groups(job)
    assert len(gs) == 12 and {g.altitude_m for g in gs} == {200.0, 500.0}
    from datasets.synth.generate import conditions_of

    per = {r: conditions_of(job, r) for r in job.regions}
    assert all(len(c) == 5 for c in per.values())
    assert sum("rain" in c for c in per.values()) == 3 and sum("cloudy" in c for c in per.values()) == 3
    assert sum(len(conditions_of(job, g.region)) * job.frames for g in gs) == 54000  # as SynthCity-6


def test_preview_sheet(tiny_world_out, tmp_path):
    from datasets.synth.preview import write_preview

    seq = find_sequences(tiny_world_out)[0]
    path = write_preview([seq], tmp_path / "sheet.png", columns=2, thumb=96)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 1_500_000
    r = run_module(
        "datasets.synth",
        "preview",
        "--sequence",
        str(seq),
        "--out",
        str(tmp_path / "s2.png"),
        "--columns",
        "2",
    )
    assert r.returncode == 0, r.stderr


def test_approach_writes_a_landing_sequence(tmp_path):
    from datasets.landing.sequence import LandingSequence
    from datasets.synth.approach import ApproachConfig, ApproachJob, run_approach

    world = replace(TINY_WORLD, size_m=(2048.0, 512.0), ortho=replace(TINY_WORLD.ortho, res_m=2.0))
    job = ApproachJob(str(tmp_path / "app" / "seq"), frames=3, ir=True, fog=True, world=world,
                      approach=ApproachConfig(start_ft=120.0, align_ft=60.0))  # fmt: skip
    seq = LandingSequence.open(run_approach(job))
    dp, dr = seq.check()
    assert dp < 1e-3 and dr < 1e-7  # poses.txt (camera) == poses.csv (aircraft) + calibration
    assert np.isclose(seq.aircraft["height_ft"][0], 120.0) and np.isclose(seq.aircraft["height_ft"][-1], 0.0)
    img = seq.image(1)
    assert img.shape == (512, 640, 3) and np.array_equal(img[..., 0], img[..., 2])  # IR-like grey
    assert seq.manifest["runway"]["designation"] and seq.calibration["camera"]["fx"] == 1010.7
