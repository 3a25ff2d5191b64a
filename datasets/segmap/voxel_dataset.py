"""Batches of voxelised segment observations for the SegMap descriptor (torch side).

The dataset builds whole batches in ``__getitems__``: gather the observations' points, augment the
batch at once, PCA-align and voxelise it with the vectorised ``uavloc.segments`` code the runtime
also uses, so training and inference see identical grids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.samplers import split_keys
from datasets.segmap.augment import AugmentConfig, augment_batch
from uavloc.segments.eigen_features import eigen_features
from uavloc.segments.preprocess import align_to_principal_axis, voxelize
from uavloc.segments.segmappy_io import SegmentSet


def gather_points(segments: SegmentSet, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the chosen observations, flat, with their position in ``observations`` as segment index."""
    starts = segments.offsets[observations]
    counts = segments.offsets[observations + 1] - starts
    seg_index = np.repeat(np.arange(len(observations), dtype=np.int64), counts)
    first = np.cumsum(counts) - counts
    point_index = np.arange(counts.sum(), dtype=np.int64) - first[seg_index] + starts[seg_index]
    return segments.points[point_index], seg_index


class SegmentVoxelDataset(Dataset):
    """Observations ``observations`` of ``segments``; ``targets`` (class indices) only when training."""

    def __init__(
        self,
        segments: SegmentSet,
        observations: np.ndarray,
        targets: np.ndarray | None = None,
        identity: np.ndarray | None = None,
        voxels: Sequence[int] = (32, 32, 16),
        min_extent_m: float = 0.1,
        center: str = "mean",
        align: bool = True,
        augment: AugmentConfig | None = None,
        with_eigen: bool = False,
        seed: int = 0,
    ):
        self.segments = segments
        self.observations = np.asarray(observations, dtype=np.int64)
        self.targets = None if targets is None else np.asarray(targets, dtype=np.int64)
        # Identity per observation of ``segments`` (segment_id merged by matches); defaults to segment_id.
        self.identity = segments.segment_ids if identity is None else np.asarray(identity, dtype=np.int64)
        self.voxels = tuple(int(v) for v in voxels)
        self.min_extent_m = float(min_extent_m)
        self.center = center
        self.align = align
        self.augment = augment
        self.with_eigen = with_eigen
        self.seed = int(seed)

    def __len__(self) -> int:
        return len(self.observations)

    def __getitem__(self, key: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.__getitems__([key]).items()}

    def __getitems__(self, keys: Sequence[int]) -> dict[str, torch.Tensor]:
        keys = np.asarray(keys, dtype=np.int64)
        _, local = split_keys(keys, len(self.observations))
        observations = self.observations[local]
        points, seg_index = gather_points(self.segments, observations)
        n = len(observations)
        batch: dict[str, torch.Tensor] = {}
        if self.with_eigen:
            batch["eigen"] = torch.from_numpy(
                np.nan_to_num(eigen_features(points, seg_index, n)).astype(np.float32)
            )
        if self.augment is not None:
            # Seeded by (seed, the sampler's keys = epoch and index): a resumed run sees the same batches.
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, *keys.tolist()]))
            points, seg_index = augment_batch(points, seg_index, rng, self.augment, n)
        if self.align:
            points, _ = align_to_principal_axis(points, seg_index, n)
        grids, scales = voxelize(points, seg_index, n, self.voxels, self.min_extent_m, self.center)
        batch.update(
            voxels=torch.from_numpy(grids).unsqueeze(1),
            scales=torch.from_numpy(scales),
            segment_id=torch.from_numpy(self.identity[observations]),
            index=torch.from_numpy(observations),
        )
        if self.targets is not None:
            batch["target"] = torch.from_numpy(self.targets[local])
        return batch
