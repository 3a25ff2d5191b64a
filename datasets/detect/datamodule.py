"""LightningDataModule of a YOLO or COCO detection set; splits from ``data.yaml`` or by group (clip), never by frame.

A missing set can be produced on first use: ``source.kind=halmstad`` converts the real clips,
``source.kind=synth`` renders synthetic aerial targets (``datasets.synth.aerial_targets``).
"""

from __future__ import annotations

import fnmatch
from pathlib import Path
from typing import Any

import numpy as np
from torch.utils.data import DataLoader

from datasets.datamodule import GroupSplitDataModule, split_groups
from datasets.detect.augment import AugmentConfig
from datasets.detect.coco_format import read_coco
from datasets.detect.dataset import DetectionDataset, collate_detections
from datasets.detect.records import DetSet
from datasets.detect.yolo_format import MANIFEST, read_yolo
from datasets.samplers import EpochSampler
from uavloc.errors import ConfigError, DataError


class DetectDataModule(GroupSplitDataModule):
    """Loads ``root`` (YOLO ``data.yaml`` or a COCO ``annotations`` JSON) and serves detection batches."""

    def __init__(
        self,
        root: str,
        format: str = "yolo",
        annotations: str | None = None,
        source: dict[str, Any] | None = None,
        image_size: int = 640,
        augment: dict[str, Any] | None = None,
        max_epochs: int | None = None,
        groups_include: str | None = None,
        max_images_per_split: int | None = None,
        **loader_options: Any,
    ):
        super().__init__(**loader_options)
        if format not in ("yolo", "coco"):
            raise ConfigError(f"data.format={format}: choose yolo or coco")
        if image_size % 32:
            raise ConfigError(f"data.image_size={image_size}: must be a multiple of 32")
        self.root = Path(root)
        self.format = format
        self.annotations = annotations
        self.source = dict(source or {})
        self.image_size = int(image_size)
        self.augment = AugmentConfig(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in (augment or {}).items()}
        )
        self.max_epochs = max_epochs
        self.groups_include = groups_include
        self.max_images_per_split = max_images_per_split
        self._set: DetSet | None = None
        self._split: dict[str, np.ndarray] = {}

    def prepare_data(self) -> None:
        present = (
            (self.root / MANIFEST).is_file()
            if self.format == "yolo"
            else bool(self.annotations) and Path(self.annotations).is_file()
        )
        if present:
            return
        kind = self.source.get("kind")
        options = {k: v for k, v in self.source.items() if k != "kind"}
        if kind == "halmstad":
            from datasets.detect.halmstad import HalmstadJob, convert_halmstad

            convert_halmstad(HalmstadJob(out=str(self.root), **options))
        elif kind == "synth":
            from datasets.synth.aerial_targets import AerialTargetsConfig, write_aerial_targets

            write_aerial_targets(self.root, AerialTargetsConfig(**options))
        else:
            where = self.annotations if self.format == "coco" else self.root / MANIFEST
            raise DataError(
                f"data.root={self.root}: {where} not found; point data.root at a YOLO set, or set "
                "data.source.kind=halmstad|synth to create it"
            )

    def _load(self) -> None:
        if self._set is not None:
            return
        self.prepare_data()
        if self.format == "yolo":
            det = read_yolo(self.root)
        else:
            det = read_coco(self.annotations, self.root)
        if self.groups_include:
            keep = [i for i, r in enumerate(det.records) if fnmatch.fnmatch(r.group, self.groups_include)]
            if not keep:
                raise DataError(f"data.groups_include={self.groups_include}: no group of {self.root} matches")
            remap = -np.ones(len(det), np.int64)
            remap[keep] = np.arange(len(keep))
            splits = {s: remap[v][remap[v] >= 0] for s, v in det.splits.items()}
            det = DetSet([det.records[i] for i in keep], det.class_names, splits, det.root)
        if det.splits:
            self._split = dict(det.splits)
        else:
            groups = split_groups(det.groups(), self.split_fractions, self.split_seed)
            g = det.groups()
            self._split = {s: np.flatnonzero(np.isin(g, v)) for s, v in groups.items()}
        if self.max_images_per_split:  # evenly spaced subset: quick runs keep every clip
            for s, idx in self._split.items():
                if len(idx) > self.max_images_per_split:
                    pick = np.linspace(0, len(idx) - 1, self.max_images_per_split).round().astype(int)
                    self._split[s] = idx[pick]
        self._set = det

    @property
    def class_names(self) -> list[str]:
        self._load()
        return list(self._set.class_names)

    def model_overrides(self) -> dict[str, Any]:
        return {"net.n_classes": len(self.class_names), "net.class_names": self.class_names}

    def setup(self, stage: str | None = None) -> None:
        self._load()

    def records(self, split: str) -> list:
        self._load()
        if split not in self._split:
            raise ConfigError(f"data.split={split}: the set has no {split} split")
        return [self._set.records[i] for i in self._split[split]]

    def build_dataset(self, split: str) -> DetectionDataset:
        train = split == "train"
        return DetectionDataset(
            self.records(split), self.image_size, train, self.augment if train else None, seed=self.seed,
            max_epochs=self.max_epochs,
        )  # fmt: skip

    def _loader(self, split: str, train: bool) -> DataLoader:
        dataset = self.dataset(split)
        sampler = EpochSampler(len(dataset), shuffle=train, seed=self.seed, drop_last=train)
        return DataLoader(
            dataset,
            batch_size=self.batch_size if train else self.eval_batch_size,
            sampler=sampler,
            drop_last=train and len(sampler) > self.batch_size,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.persistent_workers and self.num_workers > 0,
            collate_fn=collate_detections,
        )
