"""Warm-up + cosine: checked step by step against torch's own CosineAnnealingLR, inside a real Trainer."""

from __future__ import annotations

import functools

import pytest
import pytorch_lightning as pl
import torch
from torch import nn
from torch.utils.data import DataLoader, TensorDataset

from train.schedulers import warmup_cosine
from train.tasks.base import BaseTask
from uavloc.errors import ConfigError

LR, WARM, FINAL, BATCHES, EPOCHS = 0.01, 6, 0.1, 12, 2


class _Regression(BaseTask):
    family = "test"

    def training_step(self, batch, batch_idx):
        x, y = batch
        return nn.functional.mse_loss(self.net(x), y)


class _RecordLR(pl.Callback):
    def __init__(self) -> None:
        self.lrs: list[float] = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.lrs.append(trainer.optimizers[0].param_groups[0]["lr"])


def _fit(task: BaseTask, tmp_path, **trainer_kwargs) -> None:
    data = TensorDataset(torch.randn(BATCHES * 4, 3), torch.randn(BATCHES * 4, 1))
    trainer = pl.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False,
                         enable_model_summary=False, default_root_dir=tmp_path, **trainer_kwargs)  # fmt: skip
    trainer.fit(task, DataLoader(data, batch_size=4))


def _task(**schedule) -> _Regression:
    return _Regression(nn.Linear(3, 1), functools.partial(torch.optim.SGD, lr=LR),
                       functools.partial(warmup_cosine, **schedule))  # fmt: skip


def test_warmup_cosine_follows_torch_cosine_after_a_linear_warmup(tmp_path):
    record = _RecordLR()
    _fit(_task(warmup_steps=WARM, final_ratio=FINAL), tmp_path, max_epochs=EPOCHS, callbacks=[record])

    total = BATCHES * EPOCHS  # the trainer's estimated_stepping_batches, filled in by BaseTask
    reference_opt = torch.optim.SGD([nn.Parameter(torch.zeros(1))], lr=LR)
    reference = torch.optim.lr_scheduler.CosineAnnealingLR(reference_opt, T_max=total, eta_min=FINAL * LR)
    cosine = []
    for _ in range(total):
        cosine.append(reference_opt.param_groups[0]["lr"])
        reference_opt.step()
        reference.step()
    expected = [c * min(step / WARM, 1.0) for step, c in enumerate(cosine)]
    assert len(record.lrs) == total
    assert record.lrs == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert record.lrs[BATCHES - 1] != record.lrs[BATCHES - 2]  # stepped per batch, not per epoch


@pytest.mark.parametrize("kwargs", [dict(warmup_steps=-1), dict(final_ratio=1.5), dict(start=-0.1)])
def test_warmup_cosine_refuses_bad_settings(kwargs):
    opt = torch.optim.SGD([nn.Parameter(torch.zeros(1))], lr=LR)
    with pytest.raises(ConfigError, match="model.scheduler"):
        warmup_cosine(opt, total_steps=10, **kwargs)


def test_warmup_cosine_needs_a_bounded_run(tmp_path):
    with pytest.raises(ConfigError, match="trainer.max_epochs or trainer.max_steps"):
        _fit(_task(warmup_steps=WARM), tmp_path, max_epochs=-1, max_time="00:00:01:00")


@pytest.mark.parametrize(
    "bounds",
    [dict(max_epochs=-1, max_steps=BATCHES * EPOCHS), dict(max_epochs=10, max_steps=BATCHES * EPOCHS),
     dict(max_epochs=EPOCHS), dict(max_epochs=EPOCHS, accumulate_grad_batches=3)],
)  # fmt: skip
def test_milestones_land_on_epoch_boundaries_whatever_bounds_the_run(tmp_path, bounds):
    """``steps_per_epoch`` comes from the loader, not total steps / max_epochs (wrong when max_steps ends the run)."""
    from train.tasks.instseg import warmup_multistep

    record = _RecordLR()
    schedule = functools.partial(warmup_multistep, warmup_iters=0, milestones=(1,), gamma=0.1)
    task = _Regression(nn.Linear(3, 1), functools.partial(torch.optim.SGD, lr=LR), schedule)
    _fit(task, tmp_path, callbacks=[record], **bounds)

    accumulate = bounds.get("accumulate_grad_batches", 1)
    per_epoch = BATCHES // accumulate  # optimiser steps per epoch
    # the recorder sees every batch; the LR changes only after an optimiser step
    steps_seen = [i // accumulate for i in range(len(record.lrs))]
    expected = [LR * (0.1 if step >= per_epoch else 1.0) for step in steps_seen]
    assert len(record.lrs) == BATCHES * EPOCHS
    assert record.lrs == pytest.approx(expected, rel=1e-9)
