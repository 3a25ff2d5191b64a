"""Base LightningDataModule: splits by group (sequence, segment, clip, region), never by frame.

A "group" is whatever must not straddle two splits: every frame of a flight, every observation of a
segment. Test groups are therefore unseen in training, which is what a held-out evaluation means.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pytorch_lightning as pl
from torch.utils.data import DataLoader, Dataset

from datasets.samplers import EpochSampler
from uavloc.errors import ConfigError

SPLITS = ("train", "val", "test")


def split_groups(
    groups: Sequence[Any], fractions: Sequence[float] = (0.7, 0.15, 0.15), seed: int = 0
) -> dict[str, np.ndarray]:
    """Assign each distinct group to train/val/test by a seeded shuffle; the same inputs give the same split."""
    fractions = np.asarray(fractions, dtype=np.float64)
    if fractions.shape != (3,) or np.any(fractions < 0) or not np.isclose(fractions.sum(), 1.0):
        raise ConfigError(
            f"data.split_fractions={fractions.tolist()}: give 3 non-negative fractions summing to 1"
        )
    unique = np.unique(np.asarray(groups))
    order = np.random.default_rng(seed).permutation(len(unique))
    n_val = int(round(fractions[1] * len(unique)))
    n_test = int(round(fractions[2] * len(unique)))
    if len(unique) >= 3:  # every split non-empty whenever it was asked for
        n_val = max(n_val, 1 if fractions[1] > 0 else 0)
        n_test = max(n_test, 1 if fractions[2] > 0 else 0)
    n_train = len(unique) - n_val - n_test
    if n_train < 1:
        raise ConfigError(f"only {len(unique)} groups: too few to split by {fractions.tolist()}; add data")
    shuffled = unique[order]
    return {
        "train": np.sort(shuffled[:n_train]),
        "val": np.sort(shuffled[n_train : n_train + n_val]),
        "test": np.sort(shuffled[n_train + n_val :]),
    }


def passthrough_collate(batch: Any) -> Any:
    """For datasets that build whole batches in ``__getitems__``."""
    return batch


class GroupSplitDataModule(pl.LightningDataModule):
    """Loaders over datasets that subclasses build per split; ``split`` picks what ``test`` evaluates."""

    def __init__(
        self,
        batch_size: int = 32,
        eval_batch_size: int | None = None,
        num_workers: int = 0,
        pin_memory: bool = False,
        persistent_workers: bool = True,
        multiprocessing_context: str | None = None,
        split: str = "test",
        split_fractions: Sequence[float] = (0.7, 0.15, 0.15),
        split_seed: int = 0,
        seed: int = 0,
    ):
        super().__init__()
        if split not in SPLITS:
            raise ConfigError(f"data.split={split}: choose one of {', '.join(SPLITS)}")
        if batch_size < 1:
            raise ConfigError(f"data.batch_size={batch_size}: must be >= 1")
        self.batch_size = int(batch_size)
        self.eval_batch_size = int(eval_batch_size or batch_size)
        self.num_workers = int(num_workers)
        self.pin_memory = bool(pin_memory)
        self.persistent_workers = bool(persistent_workers)
        # "spawn" for datasets that open GL/EGL contexts: a forked worker inherits the parent's driver
        # threads (after any render in the parent) and hangs when it opens its own context.
        self.multiprocessing_context = multiprocessing_context
        self.split = split
        self.split_fractions = tuple(split_fractions)
        self.split_seed = int(split_seed)
        self.seed = int(seed)
        self._datasets: dict[str, Dataset] = {}

    def build_dataset(self, split: str) -> Dataset:
        """The dataset of one split (subclasses)."""
        raise NotImplementedError

    def dataset(self, split: str) -> Dataset:
        if split not in self._datasets:
            self._datasets[split] = self.build_dataset(split)
            if len(self._datasets[split]) == 0:
                raise ConfigError(f"the {split} split is empty; add data or change data.split_fractions")
        return self._datasets[split]

    def _loader(self, split: str, train: bool) -> DataLoader:
        dataset = self.dataset(split)
        sampler = EpochSampler(len(dataset), shuffle=train, seed=self.seed, drop_last=train)
        batched = hasattr(dataset, "__getitems__")
        return DataLoader(
            dataset,
            batch_size=self.batch_size if train else self.eval_batch_size,
            sampler=sampler,
            drop_last=train and len(sampler) > self.batch_size,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.persistent_workers and self.num_workers > 0,
            multiprocessing_context=self.multiprocessing_context if self.num_workers > 0 else None,
            collate_fn=passthrough_collate if batched else None,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", train=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", train=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.split, train=False)
