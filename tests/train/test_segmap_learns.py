"""Slow: the SegMap descriptor, trained for a few epochs, separates unseen segments better than chance
and than its own untrained start (run with `make test-slow`)."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_module


@pytest.mark.slow
def test_segmap_training_improves_unseen_segment_retrieval(tmp_path):
    common = [
        "experiment=segmap_synth",
        f"paths.log_dir={tmp_path}",
        f"data.root={tmp_path / 'segments'}",
        "data.synth.n_objects=200",
        "data.num_workers=0",
        "callbacks.progress_bar=null",
    ]
    untrained = run_module(
        "train", *common, "run_name=untrained", "trainer.max_epochs=1", "trainer.limit_train_batches=1"
    )
    assert untrained.returncode == 0, untrained.stderr[-3000:]
    trained = run_module("train", *common, "run_name=trained", "trainer.max_epochs=12", timeout=1500)
    assert trained.returncode == 0, trained.stderr[-3000:]
    before = json.loads((tmp_path / "train" / "untrained" / "metrics.json").read_text())["metrics"]
    after = json.loads((tmp_path / "train" / "trained" / "metrics.json").read_text())["metrics"]
    print("untrained", before, "trained", after)
    assert after["test/roc_auc"] > 0.75, after
    assert after["test/roc_auc"] > before["test/roc_auc"] + 0.1, (before, after)
    assert after["test/top5"] > before["test/top5"], (before, after)
