"""The entry points as a user runs them: every experiment under fast_dev_run, one-line errors, eval, export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.conftest import REPO_ROOT, TINY_PILOT, TINY_SEGMAP, run_module

EXPERIMENTS = sorted(p.stem for p in (REPO_ROOT / "configs" / "experiment").glob("*.yaml"))


def _extra_args(experiment: str, request) -> list[str]:
    """What an experiment needs beyond its defaults to run on tiny data in a test."""
    if experiment.startswith("segmap"):
        return [*TINY_SEGMAP, f"data.root={request.getfixturevalue('tiny_segment_root')}"]
    if experiment.startswith("pilot"):
        # Three tiny regions: split them train/val/test (pilot_demo names a test region of its own world).
        return [
            *TINY_PILOT,
            f"data.root={request.getfixturevalue('tiny_world_root')}",
            "data.test_regions=null",
        ]
    if experiment.startswith(("landnet", "posenet")):
        from tests.conftest import TINY_LANDING, TINY_LANDNET, TINY_POSENET

        net = TINY_POSENET if experiment.startswith("posenet") else TINY_LANDNET
        return [*TINY_LANDING, *net, f"data.root={request.getfixturevalue('tiny_landing_root')}"]
    if experiment.startswith("detect"):
        from tests.conftest import TINY_DETECT
    if experiment.startswith("detect_halmstad"):
        return [*TINY_DETECT, f"data.root={request.getfixturevalue('tiny_halmstad_root')}"]
    if experiment.startswith("detect"):
        return [*TINY_DETECT, f"data.root={request.getfixturevalue('tiny_detect_synth_root')}"]
    if experiment.startswith("maskrcnn"):
        from tests.conftest import TINY_MASKRCNN

        if experiment.startswith("maskrcnn_synth"):
            root = request.getfixturevalue("tiny_indoor_root")
            return [*TINY_MASKRCNN, f"data.annotations={root / 'annotations.json'}"]
        return TINY_MASKRCNN  # maskrcnn_coco: the real labelme sample in ../shared/data
    raise AssertionError(f"add test arguments for the new experiment {experiment}")


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_runs_fast_dev_run(experiment, tmp_path, request):
    result = run_module(
        "train",
        f"experiment={experiment}",
        "++trainer.fast_dev_run=true",
        f"paths.log_dir={tmp_path}",
        *_extra_args(experiment, request),
    )
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((tmp_path / "train" / experiment / "metrics.json").read_text())["metrics"]
    assert metrics, "no metrics were logged"


# null first: Hydra merges a dict into an existing one (Mask R-CNN's and segmap_synth's schedules)
WARMUP_COSINE = [
    "model.scheduler=null",
    "model.scheduler={_target_:train.schedulers.warmup_cosine,_partial_:true,warmup_steps:2}",
]


@pytest.mark.parametrize("experiment", ["detect_synth", "maskrcnn_coco"])
def test_warmup_cosine_replaces_a_task_s_own_schedule(experiment, tmp_path, request):
    """The detector and Mask R-CNN build their own schedules; the config's warm-up + cosine still wins."""
    result = run_module("train", f"experiment={experiment}", "++trainer.fast_dev_run=true",
                        f"paths.log_dir={tmp_path}", *_extra_args(experiment, request), *WARMUP_COSINE)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["experiment=segmap_synth", "+trainer.max_epoch=3"], "did you mean 'trainer.max_epochs'"),
        (
            [
                "experiment=segmap_synth",
                "data.root=/nonexistent/segments",
                "data.synthesize_if_missing=false",
            ],
            "data.root=/nonexistent/segments",
        ),
        (["experiment=segmap_synth", "model.net.n_classes=7"], "model.net.n_classes=7 but the data has"),
        (["experiment=segmap_synth", "ckpt_path=last"], "ckpt_path=last"),
        (
            [
                "experiment=segmap_synth",
                "trainer.max_epochs=-1",
                "++trainer.max_time=00:00:01:00",
                *WARMUP_COSINE,
            ],
            "set trainer.max_epochs or trainer.max_steps",
        ),
        (["experiment=segmap_synth", "model.scheduler=eta_min:0.00001"], "model.scheduler='eta_min:0.00001'"),
        (
            ["experiment=segmap_synth", "data.split=nope"],
            "data.split=nope: choose one of",
        ),  # raised under instantiate
        (
            ["experiment=segmap_synth", "model.net.center=median"],
            "model.net: center='median': choose one of mean, min_max, none",
        ),  # a ValueError of a configured constructor
        ([], "no experiment chosen"),
    ],
)
def test_user_errors_are_one_line(args, message, tmp_path, tiny_segment_root):
    base = (
        []
        if not args
        else [*TINY_SEGMAP, *([] if "data.root=" in " ".join(args) else [f"data.root={tiny_segment_root}"])]
    )
    result = run_module("train", *args, f"paths.log_dir={tmp_path}", *base)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and message in lines[0], result.stderr[-2000:]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory, tiny_segment_root):
    """One tiny real training run (2 epochs, with the weight EMA) shared by the eval/export/runtime tests."""
    logs = tmp_path_factory.mktemp("logs")
    result = run_module(
        "train",
        "experiment=segmap_synth",
        f"paths.log_dir={logs}",
        f"data.root={tiny_segment_root}",
        "trainer.max_epochs=2",
        "callbacks=ema",
        "callbacks.ema.decay=0.5",
        *TINY_SEGMAP,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return logs


def test_train_writes_checkpoints_logs_and_metrics(trained_run):
    run = trained_run / "train" / "segmap_synth"
    assert (run / "checkpoints" / "last.ckpt").is_file() and (run / "checkpoints" / "best.ckpt").is_file()
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert (run / "plots" / "roc.png").is_file()
    result = json.loads((run / "metrics.json").read_text())
    for key in ("test/roc_auc", "test/top1", "test/top5", "test/eigen_roc_auc", "val/roc_auc", "train/loss"):
        assert key in result["metrics"], key
    assert 0.0 <= result["metrics"]["test/roc_auc"] <= 1.0
    assert Path(result["best_checkpoint"]).name == "best.ckpt"


def test_the_test_after_training_scores_the_averaged_weights_eval_loads(trained_run, tiny_segment_root):
    run = trained_run / "train" / "segmap_synth"
    best = torch.load(run / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=True)
    assert "current_model_state" in best  # the EMA ran: state_dict is the average, the raw weights beside it
    result = run_module(
        "train.eval",
        "experiment=segmap_synth",
        "ckpt_path=best",
        "run_name=ema_check",
        f"train_dir={run}",
        f"paths.log_dir={trained_run}",
        f"data.root={tiny_segment_root}",
        *TINY_SEGMAP,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    trained = json.loads((run / "metrics.json").read_text())["metrics"]
    evaluated = json.loads((trained_run / "eval" / "ema_check" / "metrics.json").read_text())["metrics"]
    for key in ("test/roc_auc", "test/top1", "test/eigen_roc_auc"):
        assert evaluated[key] == pytest.approx(trained[key], abs=1e-6), key


def test_fresh_run_into_a_used_folder_is_refused(trained_run, tiny_segment_root):
    result = run_module(
        "train",
        "experiment=segmap_synth",
        f"paths.log_dir={trained_run}",
        f"data.root={tiny_segment_root}",
        *TINY_SEGMAP,
    )
    assert result.returncode == 2 and "resume with ckpt_path=last" in result.stderr


def test_overwrite_starts_the_folder_afresh(tmp_path, tiny_segment_root):
    run = tmp_path / "train" / "again"
    (run / "tensorboard").mkdir(parents=True)
    stale_events = run / "tensorboard" / "events.out.tfevents.1.stale"
    stale_events.write_bytes(b"an earlier run")
    (run / "checkpoints").mkdir()
    stale_ckpt = run / "checkpoints" / "epoch=41-step=999.ckpt"
    stale_ckpt.write_bytes(b"an earlier run")
    result = run_module(
        "train",
        "experiment=segmap_synth",
        f"paths.log_dir={tmp_path}",
        f"data.root={tiny_segment_root}",
        "run_name=again",
        "overwrite=true",
        "test=false",
        "trainer.max_epochs=1",
        *TINY_SEGMAP,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert not stale_events.exists() and not stale_ckpt.exists()
    assert len(list((run / "tensorboard").glob("events.out.tfevents.*"))) == 1
    assert (run / "checkpoints" / "last.ckpt").is_file()


def test_eval_writes_metrics_for_the_chosen_split(trained_run, tiny_segment_root):
    result = run_module(
        "train.eval",
        "experiment=segmap_synth",
        "ckpt_path=best",
        "data.split=val",
        f"paths.log_dir={trained_run}",
        f"data.root={tiny_segment_root}",
        *TINY_SEGMAP,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads((trained_run / "eval" / "segmap_synth" / "metrics.json").read_text())
    assert out["split"] == "val" and "test/roc_auc" in out["metrics"]
    assert list((trained_run / "eval" / "segmap_synth" / "tensorboard").glob("events.out.tfevents.*"))


def test_export_then_runtime_describe_and_match(trained_run, tiny_segment_root, tmp_path):
    result = run_module("export", "experiment=segmap_synth", "ckpt_path=last", f"paths.log_dir={trained_run}")
    assert result.returncode == 0, result.stderr[-3000:]
    onnx_path = trained_run / "export" / "segmap_synth" / "segmap_synth.onnx"
    assert onnx_path.is_file()
    info = run_module("uavloc", "info", str(onnx_path))
    assert info.returncode == 0 and "family segmap" in info.stdout
    out = tmp_path / "desc.npz"
    described = run_module(
        "uavloc",
        "describe",
        "--model",
        str(onnx_path),
        "--segments",
        str(tiny_segment_root),
        "--out",
        str(out),
    )
    assert described.returncode == 0, described.stderr
    data = np.load(out)
    assert data["descriptors"].shape[1] == 16 and np.all(np.isfinite(data["descriptors"]))
    matched = run_module(
        "uavloc",
        "match",
        "--model",
        str(onnx_path),
        "--map",
        str(tiny_segment_root),
        "--query",
        str(tiny_segment_root),
        "--k",
        "3",
        "--out",
        str(tmp_path / "m.csv"),
    )
    assert matched.returncode == 0, matched.stderr
    rows = np.loadtxt(tmp_path / "m.csv", skiprows=1)
    assert rows.shape == (3 * len(data["descriptors"]), 5)
    # Each segment queried against a map holding itself finds itself first, at distance 0.
    first = rows[rows[:, 2] == 1]
    assert np.all(first[:, 0] == first[:, 3]) and np.allclose(first[:, 4], 0, atol=1e-4)


def test_export_refuses_a_checkpoint_of_another_family_and_a_missing_file(trained_run, tmp_path):
    result = run_module(
        "export",
        "experiment=segmap_synth",
        f"ckpt_path={tmp_path / 'none.ckpt'}",
        f"paths.log_dir={trained_run}",
    )
    assert result.returncode == 2 and "no such checkpoint file" in result.stderr
    bogus = tmp_path / "bogus.ckpt"
    bogus.write_bytes(b"garbage")
    result = run_module(
        "export", "experiment=segmap_synth", f"ckpt_path={bogus}", f"paths.log_dir={trained_run}"
    )
    assert result.returncode == 2 and "not a readable checkpoint" in result.stderr


@pytest.mark.slow
def test_pilot_train_eval_with_baselines_and_export(tmp_path, tiny_world_root):
    common = [f"paths.log_dir={tmp_path}", f"data.root={tiny_world_root}", *TINY_PILOT]
    trained = run_module(
        "train",
        "experiment=pilot_synth",
        "trainer.max_epochs=1",
        "trainer.limit_train_batches=2",
        "test=false",
        *common,
    )
    assert trained.returncode == 0, trained.stderr[-3000:]
    evaluated = run_module("train.eval", "experiment=pilot_synth", "ckpt_path=best", *common)
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    out = tmp_path / "eval" / "pilot_synth"
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    for method in ("", "single_hypothesis/", "grey_lm/", "sift_pnp/", "orb_pnp/", "prior/"):
        assert f"test/{method}recall_5m_5deg" in metrics, method
    table = (out / "pilot_results.md").read_text()
    assert "| all | pilot |" in table and "| all | sift_pnp |" in table
    assert (out / "plots" / "convergence_basin.png").is_file()
    exported = run_module(
        "export", "experiment=pilot_synth", "ckpt_path=best", f"paths.log_dir={tmp_path}", *TINY_PILOT[:2]
    )
    assert exported.returncode == 0, exported.stderr[-3000:]
    from uavloc.model import load

    model = load(tmp_path / "export" / "pilot_synth" / "pilot_synth.onnx", family="pilot")
    outputs = model.run(image=np.random.default_rng(0).random((1, 3, 64, 80), dtype=np.float32))
    assert outputs["features2"].shape == (1, 32, 64, 80) and outputs["features0"].shape == (1, 32, 16, 20)
    assert model.metadata.preprocessing["lm_iterations"] == [2, 3, 4]
    # The runtime flies the exported model over a held-out sequence, as `uavloc localize` does.
    from uavloc.sequence import Sequence, find_sequences

    onnx = tmp_path / "export" / "pilot_synth" / "pilot_synth.onnx"
    seq = [s for s in find_sequences(tiny_world_root) if "iowa_grid" in s.name][0]
    flown = run_module("uavloc", "localize", "--model", str(onnx), "--sequence", str(seq), "--out",
                       str(tmp_path / "fly"), "--overlay", str(tmp_path / "ar.avi"))  # fmt: skip
    assert flown.returncode == 0, flown.stderr[-3000:]
    import cv2

    video = cv2.VideoCapture(str(tmp_path / "ar.avi"))  # the AR overlay: one frame per sequence frame
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == len(Sequence.open(seq))
    assert "| sequence | frames |" in flown.stdout
    written = Sequence.open(seq)
    names = [line.split()[0] for line in (tmp_path / "fly" / "poses.txt").read_text().splitlines()]
    assert names == written.names
    summary = json.loads((tmp_path / "fly" / "summary.json").read_text())
    assert summary["frames"] == len(written) and "median_translation_m" in summary
    assert len((tmp_path / "fly" / "frames.csv").read_text().splitlines()) == len(written) + 1
    import csv

    with open(tmp_path / "fly" / "frames.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:  # an accepted row's pose is the optimiser's answer: both errors agree
        assert int(r["agreement"]) >= (1 if r["solve_error_translation_m"] else 0)
        if r["accepted"] == "1":
            assert r["solve_error_translation_m"] == r["error_translation_m"]
    wrong = run_module("uavloc", "localize", "--model", str(tmp_path / "missing.onnx"), "--sequence", str(seq),
                       "--out", str(tmp_path / "x"))  # fmt: skip
    assert wrong.returncode == 2 and wrong.stderr.count("\n") == 1 and "missing.onnx" in wrong.stderr
