"""Reseed every RNG at the start of each training epoch from (seed, epoch, rank).

Lightning restores weights, optimiser and schedulers on resume but not the RNG streams; seeding per
epoch makes epoch ``e`` depend only on the checkpoint it starts from, so ``ckpt_path=last``
continues exactly as the uninterrupted run would have (given the data pipeline also seeds its
augmentation from (seed, epoch, index), as ours does).
"""

from __future__ import annotations

import random

import numpy as np
import pytorch_lightning as pl
import torch


def epoch_seed(seed: int, epoch: int, rank: int) -> int:
    """A 32-bit seed unique to (seed, epoch, rank)."""
    return int(np.random.SeedSequence([seed, epoch, rank]).generate_state(1)[0])


class EpochSeed(pl.Callback):
    """Seeds python, numpy and torch (all devices) at ``on_train_epoch_start``."""

    def __init__(self, seed: int = 0):
        self.seed = int(seed)

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        value = epoch_seed(self.seed, trainer.current_epoch, trainer.global_rank)
        random.seed(value)
        np.random.seed(value)  # noqa: NPY002 - the legacy global stream is what third-party code draws from
        torch.manual_seed(value)  # also seeds every CUDA device
