"""Mask R-CNN-lite end to end as a user runs it: train (1 tiny epoch) -> train.eval -> export -> uavloc segment
(slow: `make test-slow`)."""

from __future__ import annotations

import json

import pytest

from tests.conftest import TINY_MASKRCNN, run_module
from uavloc.model import read_metadata


@pytest.mark.slow
def test_train_eval_export_segment(tmp_path, tiny_indoor_root):
    data = [*TINY_MASKRCNN, f"data.annotations={tiny_indoor_root / 'annotations.json'}"]
    logs = f"paths.log_dir={tmp_path}"
    result = run_module("train", "experiment=maskrcnn_synth", logs, "trainer.max_epochs=1",
                        "trainer.limit_train_batches=2", *data)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((tmp_path / "train" / "maskrcnn_synth" / "metrics.json").read_text())["metrics"]
    assert "test/segm_mAP" in metrics and "test/segm_AP/Box" in metrics and "train/loss_mask" in metrics
    assert (tmp_path / "train" / "maskrcnn_synth" / "plots" / "predictions.png").is_file()
    result = run_module(
        "train.eval", "experiment=maskrcnn_synth", logs, "ckpt_path=last", "data.split=val", *data
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (
        "test/bbox_mAP50"
        in json.loads((tmp_path / "eval" / "maskrcnn_synth" / "metrics.json").read_text())["metrics"]
    )
    model_data = [a for a in data if a.startswith(("model.", "data."))]  # export has no trainer/callbacks
    # a runtime graph: the mask head runs only on what `uavloc segment` keeps (score >= 0.5)
    result = run_module("export", "experiment=maskrcnn_synth", logs, "ckpt_path=last", *model_data,
                        "export.inference.score_thresh=0.5")  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    onnx = tmp_path / "export" / "maskrcnn_synth" / "maskrcnn_synth.onnx"
    assert read_metadata(onnx).preprocessing["score_thresh"] == 0.5
    result = run_module("uavloc", "segment", "--model", str(onnx), "--sequence",
                        str(tiny_indoor_root / "room002_testing"), "--out", str(tmp_path / "seg"))  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "seg" / "segments" / "manifest.json").is_file()
