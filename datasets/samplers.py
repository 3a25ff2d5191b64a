"""A sampler that shuffles by (seed, epoch), shards across DDP ranks and tells the dataset the epoch.

It yields ``epoch * len(dataset) + index`` so a dataset can seed its augmentation from
(seed, epoch, index): training is then a pure function of the checkpoint it resumes from, on one
process or many. The trainer configs set ``use_distributed_sampler: false`` so Lightning keeps it.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch.distributed as dist
from torch.utils.data import Sampler


def split_keys(keys: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(epoch, index) of the keys an ``EpochSampler`` over ``n`` items yielded."""
    keys = np.asarray(keys, dtype=np.int64)
    return keys // n, keys % n


class EpochSampler(Sampler[int]):
    """Deterministic per-epoch order, padded (or truncated with ``drop_last``) to shard evenly."""

    def __init__(
        self,
        n: int,
        shuffle: bool,
        seed: int = 0,
        num_replicas: int | None = None,
        rank: int | None = None,
        drop_last: bool = False,
    ):
        if n <= 0:
            raise ValueError("EpochSampler needs at least one item")
        if num_replicas is None:
            num_replicas = dist.get_world_size() if dist.is_available() and dist.is_initialized() else 1
        if rank is None:
            rank = dist.get_rank() if dist.is_available() and dist.is_initialized() else 0
        if not 0 <= rank < num_replicas:
            raise ValueError(f"rank {rank} is outside [0, {num_replicas})")
        self.n, self.shuffle, self.seed = int(n), bool(shuffle), int(seed)
        self.num_replicas, self.rank, self.drop_last = int(num_replicas), int(rank), bool(drop_last)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def _per_rank(self) -> int:
        if self.drop_last:
            return self.n // self.num_replicas
        return -(-self.n // self.num_replicas)

    def __len__(self) -> int:
        return self._per_rank()

    def __iter__(self) -> Iterator[int]:
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch]).permutation(self.n)
        else:
            order = np.arange(self.n)
        total = self._per_rank() * self.num_replicas
        if total > self.n:
            order = np.resize(order, total)  # pads by repeating from the start, like DistributedSampler
        order = order[:total][self.rank :: self.num_replicas]
        return iter((order + self.epoch * self.n).tolist())
