"""PiLoT training samples: a query frame, and the clean map rendered at a perturbed prior pose.

Each sample is (query image under its condition, reference render RGB + depth of the clean daytime
map at ``T_prior = Exp(delta) T_gt``, ground-truth ``T_cw``, intrinsics). Keys: ``query``, ``reference``
(float 0-1, 3xHxW), ``reference_depth`` (1xHxW m, 0 = sky), ``K``, ``T_cw`` (truth), ``T_cw_prior`` =
``T_cw_reference`` (the render pose), ``region``, ``sequence``, ``name``. ``delta = (w, v)`` lives in
the camera frame (left-multiplied, DESIGN.md): ``w`` = (pitch about x, yaw about y, roll about z) and
``v`` = (x right, y down, z forward), each uniform in ``[-max, max]``; the defaults are PiLoT's
convergence limits (papers/000 Table 2: yaw 3.5 deg, pitch 2.7 deg, roll 3.2 deg, Tx 5.6 m,
Ty 8.1 m, Tz 7.4 m), i.e. priors inside the basin. The perturbation of sample ``i`` in epoch ``e`` is
seeded by (seed, e, i) (`datasets.samplers.EpochSampler` keys), so training is reproducible.

The renderer (EGL) is created lazily in each DataLoader worker; maps are loaded once per worker.
`GeoLocDataModule` splits by region (every sequence of a region in one split), never by frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.datamodule import GroupSplitDataModule, split_groups
from datasets.samplers import split_keys
from uavloc.errors import ConfigError, DataError
from uavloc.geometry import se3_exp
from uavloc.sequence.reader import Sequence, find_sequences


@dataclass(frozen=True)
class PriorPerturbation:
    """Largest prior error per axis (uniform in [-max, max]); degrees and metres at this config boundary."""

    pitch_deg: float = 2.7
    yaw_deg: float = 3.5
    roll_deg: float = 3.2
    tx_m: float = 5.6
    ty_m: float = 8.1
    tz_m: float = 7.4
    scale: float = 1.0  # multiply all (e.g. 0.5 for an easier curriculum)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A twist ``[w, v]`` (rad, m) in the camera frame."""
        w = np.radians([self.pitch_deg, self.yaw_deg, self.roll_deg])
        v = np.array([self.tx_m, self.ty_m, self.tz_m])
        return rng.uniform(-1.0, 1.0, 6) * np.concatenate([w, v]) * self.scale


def _to_tensor(img: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))).float().div_(255.0)


class GeoLocPairs(Dataset):
    """Frames of ``sequences`` paired with reference renders; item keys may be epoch-encoded (EpochSampler)."""

    def __init__(
        self,
        sequences: list[str | Path],
        perturbation: PriorPerturbation = PriorPerturbation(),
        image_size: tuple[int, int] | None = None,
        seed: int = 0,
        near_m: float = 1.0,
        far_m: float = 20000.0,
        map_folder: str = "map",
    ):
        self.seqs = [Sequence.open(p) for p in sequences]
        if not self.seqs:
            raise ConfigError(
                "GeoLocPairs: no sequences; generate some with `python -m datasets.synth world`"
            )
        self.index = np.concatenate(
            [np.stack([np.full(len(s), k), np.arange(len(s))], 1) for k, s in enumerate(self.seqs)]
        )
        self.perturbation, self.seed = perturbation, int(seed)
        self.image_size = image_size  # (width, height) or None = native
        self.near_m, self.far_m = near_m, far_m
        self.map_folder = map_folder
        self._renderer = None
        self._scenes: dict[str, Any] = {}

    def __len__(self) -> int:
        return len(self.index)

    def __getstate__(self) -> dict[str, Any]:
        # Workers (spawned) open their own renderer and scenes; GL objects never cross processes.
        return {**self.__dict__, "_renderer": None, "_scenes": {}}

    def _scene(self, seq: Sequence):
        rel = seq.manifest.get(self.map_folder)
        if rel is None:
            raise DataError(
                f"{seq.folder}: manifest has no '{self.map_folder}' entry pointing at the region's maps"
            )
        path = (seq.folder / rel / "geomap").resolve()
        if str(path) not in self._scenes:
            from uavloc.map import GeoMap
            from uavloc.render import Scene

            if not (path / "manifest.json").is_file():
                raise DataError(f"{path}: the map of {seq.folder.name} is missing")
            self._scenes[str(path)] = Scene.from_geomap(GeoMap.load(path))
        return self._scenes[str(path)]

    def _render(self, seq: Sequence, cam, T_cw: np.ndarray):
        if self._renderer is None:
            from uavloc.render import Renderer

            self._renderer = Renderer(cam.width, cam.height)
        return self._renderer.render(self._scene(seq), cam, T_cw, near=self.near_m, far=self.far_m)

    def __getitem__(self, key: int) -> dict[str, Any]:
        epoch, i = split_keys(np.array([key]), len(self))
        epoch, i = int(epoch[0]), int(i[0])
        k, f = self.index[i]
        seq = self.seqs[k]
        cam = seq.cameras[f]
        query = seq.image(f)
        if self.image_size is not None and (cam.width, cam.height) != tuple(self.image_size):
            W, H = self.image_size
            query = cv2.resize(query, (W, H), interpolation=cv2.INTER_AREA)
            cam = cam.resized(W, H)
        rng = np.random.default_rng([self.seed, epoch, i])
        T_gt = seq.T_cw[f]
        T_prior = se3_exp(self.perturbation.sample(rng)) @ T_gt
        ref = self._render(seq, cam, T_prior)
        return {
            "query": _to_tensor(query),
            "reference": _to_tensor(ref.rgb),
            "reference_depth": torch.from_numpy(ref.depth)[None],
            "K": torch.from_numpy(cam.K).float(),
            "T_cw": torch.from_numpy(T_gt).float(),
            "T_cw_prior": torch.from_numpy(T_prior).float(),
            "T_cw_reference": torch.from_numpy(T_prior).float(),  # the reference is rendered at the prior
            "region": seq.region or "",
            "condition": seq.condition or "",
            "altitude_m": float(seq.manifest.get("altitude_m", float("nan"))),
            "sequence": seq.folder.name,
            "name": seq.names[f],
        }


class GeoLocDataModule(GroupSplitDataModule):
    """Sequences under ``root`` split by region (``split_groups``), or by explicit ``test_regions``.

    Workers are spawned, not forked, by default: every sample is rendered with EGL (see
    ``GroupSplitDataModule.multiprocessing_context``).
    """

    def __init__(
        self,
        root: str,
        perturbation: PriorPerturbation = PriorPerturbation(),
        image_size: tuple[int, int] | None = None,
        test_regions: list[str] | None = None,
        synthesize_if_missing: bool = False,
        synth: dict[str, Any] | None = None,
        **kw: Any,
    ):
        kw.setdefault("multiprocessing_context", "spawn")
        super().__init__(**kw)
        self.root = root
        self.synthesize_if_missing = synthesize_if_missing
        self.synth = dict(synth or {})
        self.perturbation = (
            PriorPerturbation(**perturbation) if isinstance(perturbation, Mapping) else perturbation
        )
        self.image_size = tuple(image_size) if image_size is not None else None
        self.test_regions = list(test_regions) if test_regions else None

    def prepare_data(self) -> None:
        """Generate the synthetic world into ``root`` when asked and nothing complete is there yet."""
        if find_sequences(self.root):
            return
        if not self.synthesize_if_missing:
            raise DataError(
                f"data.root={self.root}: no complete sequences there; point data.root at a sequence folder or "
                f"generate one with `python -m datasets.synth world --out {self.root}`"
            )
        from datasets.synth.generate import run_world, world_job

        run_world(world_job(str(self.root), **self.synth))

    def setup(self, stage: str | None = None) -> None:
        self.prepare_data()

    def split_of_regions(self) -> dict[str, list[Path]]:
        seqs = find_sequences(self.root)
        if not seqs:
            raise ConfigError(
                f"data.root={self.root}: no complete sequences; run `python -m datasets.synth world`"
            )
        region = {p: Sequence.open(p).region or p.name for p in seqs}
        names = sorted(set(region.values()))
        if self.test_regions is not None:
            rest = [n for n in names if n not in self.test_regions]
            sp = (
                split_groups(rest, (0.85, 0.15, 0.0), self.split_seed)
                if len(rest) >= 2
                else {"train": np.array(rest), "val": np.array([])}
            )
            parts = {
                "train": list(sp["train"]),
                "val": list(sp["val"]),
                "test": [n for n in names if n in self.test_regions],
            }
        else:
            sp = split_groups(names, self.split_fractions, self.split_seed)
            parts = {k: list(v) for k, v in sp.items()}
        return {k: [p for p in seqs if region[p] in set(v)] for k, v in parts.items()}

    def build_dataset(self, split: str) -> Dataset:
        return GeoLocPairs(self.split_of_regions()[split], self.perturbation, self.image_size, seed=self.seed)
