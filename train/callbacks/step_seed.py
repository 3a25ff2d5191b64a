"""Reseed every RNG before each training step from (seed, global step, rank).

Lightning restores weights, optimiser and schedulers on resume but not the RNG streams, and which
hooks draw from them in which order differs between a fresh and a resumed run (data-loader
iterators draw a base seed, for one). Seeding per step makes step ``s`` depend only on the state it
starts from, so ``ckpt_path=last`` continues exactly as the uninterrupted run would have (the data
pipeline seeds its augmentation from (seed, epoch, index) for the same reason).
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import pytorch_lightning as pl
import torch


def step_seed(seed: int, step: int, rank: int) -> int:
    """A 32-bit seed unique to (seed, step, rank)."""
    return int(np.random.SeedSequence([seed, step, rank]).generate_state(1)[0])


class StepSeed(pl.Callback):
    """Seeds python, numpy and torch (all devices) at ``on_train_batch_start``."""

    def __init__(self, seed: int = 0):
        self.seed = int(seed)

    def on_train_batch_start(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, batch: Any, batch_idx: int
    ) -> None:
        value = step_seed(self.seed, trainer.global_step, trainer.global_rank)
        random.seed(value)
        np.random.seed(value)  # noqa: NPY002 - the legacy global stream is what third-party code draws from
        torch.manual_seed(value)  # also seeds every CUDA device
