"""DataModule of COCO instance segmentation: one file split by group, or separate train/val/test files.

Groups (``sequence`` of an image entry when the file has one, e.g. a synthetic room flight; else the
image itself) never straddle two splits. ``synthesize_if_missing`` writes the synthetic RGB-D
indoor set (`datasets.synth.indoor`) to ``root`` on first use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from datasets.datamodule import GroupSplitDataModule, split_groups
from datasets.instseg.coco import CocoInstances
from datasets.instseg.dataset import InstanceSegDataset
from uavloc.errors import ConfigError, DataError


class InstanceSegDataModule(GroupSplitDataModule):
    """``annotations`` (+ optional ``val_annotations`` / ``test_annotations``) -> Mask R-CNN batches."""

    def __init__(
        self,
        annotations: str,
        image_root: str | None = None,
        val_annotations: str | None = None,
        test_annotations: str | None = None,
        synthesize_if_missing: bool = False,
        synth: dict[str, Any] | None = None,
        flip_prob: float = 0.5,
        **loader_options: Any,
    ):
        super().__init__(**loader_options)
        self.annotations = Path(annotations)
        self.image_root = image_root
        self.val_annotations = val_annotations
        self.test_annotations = test_annotations
        self.synthesize_if_missing = bool(synthesize_if_missing)
        self.synth = dict(synth or {})
        self.flip_prob = float(flip_prob)
        if not 0.0 <= self.flip_prob <= 1.0:
            raise ConfigError(f"data.flip_prob={flip_prob}: must lie in [0, 1]")
        self._files: dict[str, CocoInstances] = {}
        self._split: dict[str, np.ndarray] = {}

    def prepare_data(self) -> None:
        if self.annotations.is_file():
            return
        if not self.synthesize_if_missing:
            raise DataError(
                f"data.annotations={self.annotations}: no such COCO file; point it at an instances JSON, or "
                "set data.synthesize_if_missing=true to generate the synthetic indoor set"
            )
        from datasets.synth.indoor import IndoorConfig, write_indoor_dataset

        write_indoor_dataset(self.annotations.parent, IndoorConfig(**self.synth))

    def _load(self) -> None:
        if self._files:
            return
        self.prepare_data()
        main = CocoInstances(self.annotations, self.image_root)
        main.check_images_exist()
        separate = {"val": self.val_annotations, "test": self.test_annotations}
        if any(separate.values()):
            self._files["train"] = main
            self._split["train"] = np.arange(len(main))
            for split, path in separate.items():
                coco = CocoInstances(path, self.image_root) if path else main
                if coco.class_names != main.class_names:
                    raise DataError(
                        f"{path}: classes {coco.class_names} differ from {self.annotations}'s {main.class_names}"
                    )
                coco.check_images_exist()
                self._files[split] = coco
                self._split[split] = np.arange(len(coco))
            return
        groups = np.array([r.group for r in main.images])
        parts = split_groups(groups, self.split_fractions, self.split_seed)
        for split, ids in parts.items():
            self._files[split] = main
            self._split[split] = np.flatnonzero(np.isin(groups, ids))

    @property
    def class_names(self) -> list[str]:
        self._load()
        return list(self._files["train"].class_names)

    def coco(self, split: str) -> CocoInstances:
        """The COCO file a split reads (its ground truth scores the predictions)."""
        self._load()
        return self._files[split]

    def model_overrides(self) -> dict[str, Any]:
        """The model keys this data fixes: the class names (and so the class count)."""
        return {"net.class_names": self.class_names}

    def setup(self, stage: str | None = None) -> None:
        self._load()

    def build_dataset(self, split: str) -> InstanceSegDataset:
        self._load()
        return InstanceSegDataset(
            self._files[split],
            self._split[split],
            train=split == "train",
            flip_prob=self.flip_prob,
            seed=self.seed,
        )
