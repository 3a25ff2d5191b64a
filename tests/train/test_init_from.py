"""init_from starts a fresh run from another run's weights (fine-tuning); wrong inputs are one-line errors."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import TINY_SEGMAP, run_module
from train.checkpoint import check_family, init_weights, load_task, read_checkpoint


def _train(logs, root, run_name, *extra):
    return run_module(
        "train", "experiment=segmap_synth", f"paths.log_dir={logs}", f"data.root={root}",
        f"run_name={run_name}", "test=false", "trainer.max_epochs=1", *TINY_SEGMAP, *extra,
    )  # fmt: skip


def test_init_from_loads_matching_weights_and_starts_a_fresh_schedule(tmp_path, tiny_segment_root):
    assert _train(tmp_path, tiny_segment_root, "base").returncode == 0
    base_ckpt = tmp_path / "train" / "base" / "checkpoints" / "last.ckpt"
    base = read_checkpoint(base_ckpt)

    # Python level: a perturbed task gets every tensor back; a tensor of another shape stays fresh.
    task, _ = load_task(base_ckpt)
    with torch.no_grad():
        for p in task.parameters():
            p.add_(1.0)
    changed = dict(base["state_dict"])
    name = next(k for k, v in changed.items() if v.ndim == 2)
    changed[name] = torch.zeros(3, 3)
    torch.save({**base, "state_dict": changed}, tmp_path / "odd.ckpt")
    odd = check_family(tmp_path / "odd.ckpt", base["uavloc"]["family"], "init_from")
    loaded, skipped = init_weights(task, odd, tmp_path / "odd.ckpt")
    assert skipped == [name] and loaded == len(changed) - 1
    for key, value in task.state_dict().items():
        if key != name:
            assert torch.equal(value, base["state_dict"][key]), key

    # CLI: the tuned run starts at step 0 from the base weights and trains its own epoch.
    tuned = _train(tmp_path, tiny_segment_root, "tuned", f"init_from={base_ckpt}")
    assert tuned.returncode == 0, tuned.stderr[-3000:]
    assert "tensors loaded" in tuned.stdout + tuned.stderr
    after = read_checkpoint(tmp_path / "train" / "tuned" / "checkpoints" / "last.ckpt")
    assert after["global_step"] == base["global_step"]  # one epoch of its own, not base's + one


@pytest.mark.slow
def test_init_from_refuses_another_family_and_resume_together(tmp_path, tiny_segment_root):
    assert _train(tmp_path, tiny_segment_root, "base").returncode == 0
    base_ckpt = tmp_path / "train" / "base" / "checkpoints" / "last.ckpt"
    both = _train(tmp_path, tiny_segment_root, "base", f"init_from={base_ckpt}", "ckpt_path=last")
    assert both.returncode == 2 and "pass one" in both.stderr and "Traceback" not in both.stderr
    other = run_module("train", "experiment=landnet_synth", f"paths.log_dir={tmp_path}", f"init_from={base_ckpt}",
                       "trainer.fast_dev_run=true", "run_name=wrong")  # fmt: skip
    assert other.returncode == 2 and "'segmap' family" in other.stderr, other.stderr[-2000:]
