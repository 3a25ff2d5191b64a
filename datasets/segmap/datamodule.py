"""DataModule of a segmappy-layout segment database, split by segment identity.

An identity is a physical segment: all observations (duplicates) of one segment_id, merged with
the ids that ``matches_database.csv`` says are the same object. Training classifies identities;
validation and test use identities never seen in training and score descriptor retrieval.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from datasets.datamodule import GroupSplitDataModule, split_groups
from datasets.segmap.augment import AugmentConfig
from datasets.segmap.voxel_dataset import SegmentVoxelDataset
from uavloc.errors import DataError
from uavloc.segments.segmappy_io import SEGMENTS_FILE, SegmentSet, read_segment_set


def identities(segments: SegmentSet, use_matches: bool = True) -> np.ndarray:
    """Identity of every observation [S]: its segment_id, or the smallest id of its match group."""
    ids = segments.segment_ids
    if not use_matches or not segments.matches:
        return ids.copy()
    unique, inverse = np.unique(ids, return_inverse=True)
    rows = [m[np.isin(m, unique)] for m in segments.matches]
    pairs = np.concatenate(
        [np.stack([r[:-1], r[1:]], 1) for r in rows if len(r) > 1] or [np.zeros((0, 2), int)]
    )
    node = np.searchsorted(unique, pairs)
    graph = coo_matrix((np.ones(len(node)), (node[:, 0], node[:, 1])), shape=(len(unique), len(unique)))
    _, component = connected_components(graph, directed=False)
    smallest = np.full(component.max() + 1, np.iinfo(np.int64).max)
    np.minimum.at(smallest, component, unique)
    return smallest[component][inverse]


class SegmentDataModule(GroupSplitDataModule):
    """Loads ``root`` once, splits identities train/val/test, serves voxel batches."""

    def __init__(
        self,
        root: str,
        synthesize_if_missing: bool = False,
        synth: dict[str, Any] | None = None,
        voxels: Sequence[int] = (32, 32, 16),
        min_extent_m: float = 0.1,
        center: str = "mean",
        align: bool = True,
        augment: dict[str, Any] | None = None,
        min_observations: int = 2,
        use_matches: bool = True,
        **loader_options: Any,
    ):
        super().__init__(**loader_options)
        self.root = Path(root)
        self.synthesize_if_missing = synthesize_if_missing
        self.synth = dict(synth or {})
        self.voxels = tuple(int(v) for v in voxels)
        self.min_extent_m = float(min_extent_m)
        self.center = center
        self.align = align
        self.augment = AugmentConfig(**augment) if augment else None
        self.min_observations = int(min_observations)
        self.use_matches = use_matches
        self._segments: SegmentSet | None = None
        self._split: dict[str, np.ndarray] = {}
        self._classes: np.ndarray | None = None

    def prepare_data(self) -> None:
        if (self.root / SEGMENTS_FILE).is_file():
            return
        if not self.synthesize_if_missing:
            raise DataError(
                f"data.root={self.root}: no {SEGMENTS_FILE} there; point data.root at a segmappy folder, or "
                f"generate one with `python -m datasets.synth segments --out {self.root}`"
            )
        from datasets.segmap.synth import SynthConfig, write_synth_segments

        write_synth_segments(self.root, SynthConfig(**self.synth))

    def _load(self) -> None:
        if self._segments is not None:
            return
        self.prepare_data()
        segments = read_segment_set(self.root)
        identity = identities(segments, self.use_matches)
        _, inverse, counts = np.unique(identity, return_inverse=True, return_counts=True)
        keep = counts[inverse] >= self.min_observations
        if keep.sum() == 0:
            raise DataError(
                f"data.root={self.root}: no segment has {self.min_observations} observations or more"
            )
        self._segments = segments
        self._identity = identity
        groups = split_groups(identity[keep], self.split_fractions, self.split_seed)
        self._split = {name: np.flatnonzero(keep & np.isin(identity, ids)) for name, ids in groups.items()}
        self._classes = groups["train"]

    @property
    def num_classes(self) -> int:
        self._load()
        return len(self._classes)

    def model_overrides(self) -> dict[str, Any]:
        """The model keys this data fixes: one class per training identity, the voxel grid size."""
        return {"net.n_classes": self.num_classes, "net.voxels": list(self.voxels)}

    def setup(self, stage: str | None = None) -> None:
        self._load()

    def build_dataset(self, split: str) -> SegmentVoxelDataset:
        self._load()
        observations = self._split[split]
        train = split == "train"
        targets = np.searchsorted(self._classes, self._identity[observations]) if train else None
        return SegmentVoxelDataset(
            self._segments,
            observations,
            targets=targets,
            identity=self._identity,
            voxels=self.voxels,
            min_extent_m=self.min_extent_m,
            center=self.center,
            align=self.align,
            augment=self.augment if train else None,
            with_eigen=not train,
            seed=self.seed,
        )
