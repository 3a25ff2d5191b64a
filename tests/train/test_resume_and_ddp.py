"""ckpt_path=last resumes exactly; DDP on two gloo CPU processes trains and every rank agrees (slow: `make test-slow`)."""

from __future__ import annotations

import json

import pytest
import torch

from tests.conftest import TINY_SEGMAP, run_module
from train.checkpoint import read_checkpoint


def _train(logs, root, run_name, *extra):
    result = run_module(
        "train",
        "experiment=segmap_synth",
        f"paths.log_dir={logs}",
        f"data.root={root}",
        f"run_name={run_name}",
        "test=false",
        *TINY_SEGMAP,
        *extra,
    )
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.mark.slow
def test_resume_from_last_equals_the_uninterrupted_run(tmp_path, tiny_segment_root):
    _train(tmp_path, tiny_segment_root, "straight", "trainer.max_epochs=2")
    straight = read_checkpoint(tmp_path / "train" / "straight" / "checkpoints" / "last.ckpt")
    per_epoch = straight["global_step"] // 2
    # The same 2-epoch run (same LR schedule), stopped after its first epoch, then resumed.
    _train(tmp_path, tiny_segment_root, "resumed", "trainer.max_epochs=2", f"trainer.max_steps={per_epoch}")
    stopped = read_checkpoint(tmp_path / "train" / "resumed" / "checkpoints" / "last.ckpt")
    assert stopped["global_step"] == per_epoch
    _train(tmp_path, tiny_segment_root, "resumed", "trainer.max_epochs=2", "ckpt_path=last")
    resumed = read_checkpoint(tmp_path / "train" / "resumed" / "checkpoints" / "last.ckpt")
    assert straight["global_step"] == resumed["global_step"]
    for name, tensor in straight["state_dict"].items():
        assert torch.equal(tensor, resumed["state_dict"][name]), f"{name} differs after resume"


@pytest.mark.slow
def test_ddp_two_gloo_processes_agree(tmp_path, tiny_segment_root):
    _train(tmp_path, tiny_segment_root, "ddp", "trainer=ddp_cpu", "trainer.max_epochs=1")
    record = json.loads((tmp_path / "train" / "ddp" / "rank_checksums.json").read_text())
    assert record["world_size"] == 2 and record["agree"] is True
    assert len(record["checksums"]) == 2 and record["checksums"][0] == record["checksums"][1]
