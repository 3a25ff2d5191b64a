"""LandNet samples and the DataModule that splits landing sequences by approach.

Each sample is one frame of a landing sequence (`datasets.landing.sequence.LandingSequence`):

* ``image``: float 3xHxW, ImageNet-normalised RGB at ``image_size`` (augmented in training);
* ``position``: camera centre in the runway frame (ENU at runway point A, `uavloc.landing.runway`), m;
* ``quaternion``: ``R_wc`` camera -> runway frame, (w, x, y, z), w >= 0;
* ``T_bc``: the camera-to-body mount of the sequence's calibration (so the evaluation can go back to
  the aircraft pose as the runtime does); ``height_ft`` above the runway; ``approach`` (sequence
  number in the split), ``frame``, ``index`` (global, for de-duplicating across DDP ranks).

Labels are computed once per sequence with the numpy geometry of `uavloc`; images are decoded per
item. `LandingDataModule` generates the synthetic approaches on first use and splits sequences (never
frames) into train/val/test, so every model of a comparison sees the same held-out approaches.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.datamodule import GroupSplitDataModule, split_groups
from datasets.geoloc.reader import find_sequences
from datasets.landing.augment import LandingAugment
from datasets.landing.sequence import LandingSequence
from datasets.samplers import split_keys
from uavloc.errors import ConfigError, DataError
from uavloc.geometry import invert, make_pose, matrix_to_quat, quat_canonical
from uavloc.landing.runway import Runway

IMAGE_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGE_STD = np.array([0.229, 0.224, 0.225], np.float32)


def sequence_labels(seq: LandingSequence, runway: Runway) -> dict[str, np.ndarray]:
    """Per-frame camera pose in the runway frame (``T_rc``), its position/quaternion, and the mount."""
    T_rm = runway.T_runway_from(seq.origin)  # map ENU -> runway ENU
    T_rc = T_rm @ invert(seq.T_cw)
    q = quat_canonical(matrix_to_quat(T_rc[:, :3, :3]))
    height = seq.aircraft.get("height_ft")
    if height is None:  # real data without the column: height of the IMU above the threshold
        T_rb = T_rc @ invert(make_pose(seq.R_bc, seq.t_bc))[None]
        height = (T_rb[:, 2, 3] / 0.3048).astype(np.float64)
    return {
        "T_rc": T_rc,
        "position": T_rc[:, :3, 3],
        "quaternion": q,
        "T_bc": np.broadcast_to(make_pose(seq.R_bc, seq.t_bc), (len(seq), 4, 4)),
        "height_ft": np.asarray(height, np.float64),
    }


def runway_of(seq: LandingSequence, override: Mapping[str, Any] | None = None) -> Runway:
    if override:
        return Runway.from_dict(dict(override), "data.runway")
    return Runway.from_dict(seq.manifest.get("runway"), f"{seq.folder}/manifest.json")


class LandingFrames(Dataset):
    """Frames of ``sequences`` with runway-frame camera pose labels; keys may be epoch-encoded (EpochSampler)."""

    def __init__(
        self,
        sequences: Sequence[str | Path],
        image_size: Sequence[int] = (224, 224),
        augment: LandingAugment | None = None,
        seed: int = 0,
        runway: Mapping[str, Any] | None = None,
    ):
        self.seqs = [LandingSequence.open(p) for p in sequences]
        if not self.seqs:
            raise ConfigError(
                "LandingFrames: no sequences; generate some with `python -m datasets.synth approach`"
            )
        self.runway = runway_of(self.seqs[0], runway)
        for s in self.seqs[1:]:
            other = runway_of(s, runway)
            if (
                abs(other.threshold_lat_deg - self.runway.threshold_lat_deg) > 1e-7
                or abs(other.threshold_lon_deg - self.runway.threshold_lon_deg) > 1e-7
            ):
                raise DataError(
                    f"{s.folder}: another runway than {self.seqs[0].folder}; one LandNet model serves one runway"
                )
        self.labels = [sequence_labels(s, self.runway) for s in self.seqs]
        self.index = np.concatenate(
            [np.stack([np.full(len(s), k), np.arange(len(s))], 1) for k, s in enumerate(self.seqs)]
        )
        self.image_size = (int(image_size[0]), int(image_size[1]))  # (height, width)
        self.augment = augment
        self.seed = int(seed)
        self._eval_augment = LandingAugment()

    def __len__(self) -> int:
        return len(self.index)

    def positions(self) -> np.ndarray:
        return np.concatenate([lab["position"] for lab in self.labels])

    def __getitem__(self, key: int) -> dict[str, Any]:
        epoch, i = split_keys(np.array([key]), len(self))
        epoch, i = int(epoch[0]), int(i[0])
        k, f = self.index[i]
        seq, lab = self.seqs[k], self.labels[k]
        h, w = self.image_size
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, epoch, i])
            img, R = self.augment(seq.image(f), (w, h), rng, seq.cameras[f])
        else:
            img, R = self._eval_augment(seq.image(f), (w, h), None)
        img = (img - IMAGE_MEAN) / IMAGE_STD
        T_rc, q = lab["T_rc"][f], lab["quaternion"][f]
        if not np.array_equal(R, np.eye(3)):  # geometry=camera: the view was turned, so is the label
            T_rc = T_rc.copy()
            T_rc[:3, :3] = T_rc[:3, :3] @ R
            q = quat_canonical(matrix_to_quat(T_rc[:3, :3]))
        return {
            "image": torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))),
            "position": torch.from_numpy(lab["position"][f]).float(),
            "quaternion": torch.from_numpy(q).float(),
            "T_bc": torch.from_numpy(np.array(lab["T_bc"][f])).double(),
            "T_rc": torch.from_numpy(T_rc).double(),
            "height_ft": float(lab["height_ft"][f]),
            "approach": int(k),
            "frame": int(f),
            "index": int(i),
        }


class LandingDataModule(GroupSplitDataModule):
    """Landing sequences under ``root`` split by approach (``split_groups``); synthetic ones made on demand."""

    def __init__(
        self,
        root: str,
        image_size: Sequence[int] = (224, 224),
        augment: Mapping[str, Any] | None = None,
        runway: Mapping[str, Any] | None = None,
        test_approaches: Sequence[str] | None = None,
        val_fraction: float = 0.15,
        synthesize_if_missing: bool = False,
        synth: Mapping[str, Any] | None = None,
        **kw: Any,
    ):
        super().__init__(**kw)
        self.root = str(root)
        self.image_size = tuple(int(v) for v in image_size)
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"data.image_size={list(image_size)}: give [height, width], each >= 32")
        aug = dict(augment or {})
        self.augment = (
            None
            if aug.pop("enabled", True) is False
            else LandingAugment(
                **{k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in aug.items()}
            )
        )
        self.runway = dict(runway) if runway else None
        self.test_approaches = list(test_approaches) if test_approaches else None
        self.val_fraction = float(val_fraction)
        if not 0.0 <= self.val_fraction < 1.0:
            raise ConfigError(
                f"data.val_fraction={val_fraction}: give the share of the non-test approaches held for "
                "validation, in [0, 1) (default 0.15)"
            )
        self.synthesize_if_missing = bool(synthesize_if_missing)
        self.synth = dict(synth or {})
        self._splits: dict[str, list[Path]] | None = None

    def _sequences(self) -> list[Path]:
        return [p for p in find_sequences(self.root) if (p / "poses.csv").is_file()]

    def prepare_data(self) -> None:
        if self._sequences():
            return
        if not self.synthesize_if_missing:
            raise DataError(
                f"data.root={self.root}: no landing sequences there; point data.root at approach folders or "
                f"generate them with `python -m datasets.synth approach --out {self.root}/approach_000`"
            )
        synthesize_approaches(self.root, **self.synth)

    def setup(self, stage: str | None = None) -> None:
        self.prepare_data()

    def splits(self) -> dict[str, list[Path]]:
        """Sequence folders of each split (by approach, seeded)."""
        if self._splits is None:
            self.prepare_data()
            seqs = self._sequences()
            names = [p.name for p in seqs]
            if self.test_approaches is not None:
                unknown = [n for n in self.test_approaches if n not in names]
                if unknown:
                    raise ConfigError(f"data.test_approaches: {unknown} not under {self.root} (have {names})")
                rest = [n for n in names if n not in self.test_approaches]
                sp = (
                    split_groups(rest, (1.0 - self.val_fraction, self.val_fraction, 0.0), self.split_seed)
                    if len(rest) >= 2
                    else {"train": np.array(rest), "val": np.array([])}
                )
                parts = {"train": set(sp["train"]), "val": set(sp["val"]), "test": set(self.test_approaches)}
            else:
                parts = {
                    k: set(v) for k, v in split_groups(names, self.split_fractions, self.split_seed).items()
                }
            self._splits = {k: [p for p in seqs if p.name in v] for k, v in parts.items()}
        return self._splits

    def build_dataset(self, split: str) -> Dataset:
        if not self.splits()[split]:
            sizes = {k: len(v) for k, v in self.splits().items()}
            raise ConfigError(
                f"data.root={self.root}: no approach left for the {split} split (approaches per split: {sizes}); "
                "add approaches, or change data.test_approaches / data.split_fractions "
                "(data.val_fraction when data.test_approaches is set)"
            )
        return LandingFrames(
            self.splits()[split],
            self.image_size,
            self.augment if split == "train" else None,
            self.seed,
            self.runway,
        )

    def model_overrides(self) -> dict[str, Any]:
        """Position normalisation (train split mean/std in the runway frame), the runway, the image size."""
        train = self.dataset("train")
        p = train.positions()
        return {
            "net.position_mean": [float(v) for v in p.mean(0)],
            "net.position_std": [float(v) for v in np.maximum(p.std(0), 1e-3)],
            "net.runway": train.runway.to_dict(),
            "net.image_size": list(self.image_size),
        }


def synthesize_approaches(
    root: str,
    approaches: int = 8,
    frames: int = 100,
    region: str = "airfield_temperate",
    seed: int = 0,
    width: int = 160,
    height: int = 128,
    ir_every: int = 0,
    fog_every: int = 0,
    start_ft: float = 515.0,
    align_ft: float = 300.0,
    world: Mapping[str, Any] | None = None,
    shard: Sequence[int] = (0, 1),
    log: Any = print,
) -> list[Path]:
    """Render ``approaches`` seeded runway approaches (`datasets.synth.approach`) into ``root/approach_XXX``.

    The camera is the Table 2 calibration scaled to ``width`` (same field of view); every ``ir_every``-th
    approach is IR-like and every ``fog_every``-th foggy (0 = none). ``world`` overrides the map's
    `WorldConfig` (``size_m``, ``dsm_res_m``, ``ortho_res_m``) for small test maps.
    ``shard=(i, n)`` renders only the approaches ``k`` with ``k % n == i``, so ``n`` processes can
    share the work; the map always comes from ``seed``, so every shard (and a serial run) sees the same.
    """
    from datasets.synth.approach import ApproachConfig, ApproachJob, LandNetCalibration, run_approach

    index, count = (int(v) for v in shard) if len(shard) == 2 else (-1, 0)
    if not 0 <= index < count:
        raise ConfigError(
            f"shard={list(shard)}: want [i, n] with 0 <= i < n, e.g. [0, 2] in one process and [1, 2] in another"
        )
    base = LandNetCalibration()
    s = width / base.width
    if abs(height - base.height * s) > 1.0:
        raise ConfigError(
            f"data.synth: {width}x{height} changes the 640x512 aspect ratio; use height={round(base.height * s)}"
        )
    calib = replace(
        base,
        width=int(width),
        height=int(height),
        fx=base.fx * s,
        fy=base.fy * s,
        cx=(width - 1) / 2,
        cy=(height - 1) / 2,
    )
    wcfg = None
    if world:
        from datasets.synth.world.ortho import OrthoConfig
        from datasets.synth.world.region import WorldConfig

        w = dict(world)
        o = dict(w.pop("ortho", None) or {})
        if "ortho_res_m" in w:
            o["res_m"] = float(w.pop("ortho_res_m"))
        ortho = OrthoConfig(**o)
        if "size_m" in w:
            w["size_m"] = tuple(float(v) for v in w["size_m"])
        wcfg = WorldConfig(ortho=ortho, **w)
    out = []
    for k in range(index, int(approaches), count):
        ir = bool(ir_every) and k % int(ir_every) == int(ir_every) - 1
        fog = bool(fog_every) and k % int(fog_every) == int(fog_every) - 1
        job = ApproachJob(
            str(Path(root) / f"approach_{k:03d}"), region=region, frames=int(frames), seed=int(seed) + k, ir=ir, fog=fog,
            calibration=calib, depth_format=None, world=wcfg, approach=ApproachConfig(start_ft=float(start_ft), align_ft=float(align_ft)),
            maps=str(Path(root) / "maps"), map_seed=int(seed),
        )  # fmt: skip
        out.append(run_approach(job))
        if log:
            log(f"approach {k + 1}/{approaches} -> {out[-1]}")
    return out
