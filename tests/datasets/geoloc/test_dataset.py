"""PiLoT training samples: shapes, priors inside the Table-2 basin, determinism, and splits by region."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from datasets.geoloc.dataset import GeoLocDataModule, GeoLocPairs, PriorPerturbation
from tests.datasets.synth.helpers import tiny_job
from uavloc.geometry import invert, se3_log
from uavloc.sequence.reader import Sequence, find_sequences

pytest.importorskip("uavloc.render")


@pytest.fixture(scope="module")
def three_regions(tmp_path_factory):
    from datasets.synth.generate import run_world

    out = tmp_path_factory.mktemp("regions") / "out"
    job = tiny_job(out, regions=("jutland", "tuscany", "po_valley"), conditions=("sunny", "night"), frames=3)
    run_world(job, log=lambda *a: None)
    return out


def test_samples_pair_a_query_with_a_render_at_a_perturbed_prior(three_regions):
    seqs = find_sequences(three_regions)
    ds = GeoLocPairs(seqs[:2], image_size=(64, 48), seed=7)
    assert len(ds) == 6
    s = ds[4]
    assert s["query"].shape == (3, 48, 64) and s["reference"].shape == (3, 48, 64)
    assert s["reference_depth"].shape == (1, 48, 64) and (s["reference_depth"] > 0).float().mean() > 0.5
    assert np.isclose(float(s["K"][0, 0]), 64 / 96 * (96 / 2 / np.tan(np.radians(30))), rtol=1e-5)
    xi = se3_log(s["T_cw_prior"].double().numpy() @ invert(s["T_cw"].double().numpy()))
    lim = PriorPerturbation()
    bound = np.concatenate(
        [np.radians([lim.pitch_deg, lim.yaw_deg, lim.roll_deg]), [lim.tx_m, lim.ty_m, lim.tz_m]]
    )
    assert np.all(np.abs(xi) <= bound + 1e-4) and np.linalg.norm(xi) > 0
    again = ds[4]
    assert torch.equal(again["T_cw_prior"], s["T_cw_prior"]) and torch.equal(
        again["reference"], s["reference"]
    )
    other_epoch = ds[4 + len(ds)]  # EpochSampler key of epoch 1
    assert not torch.equal(other_epoch["T_cw_prior"], s["T_cw_prior"])
    assert torch.equal(other_epoch["query"], s["query"])


def test_datamodule_splits_by_region(three_regions):
    dm = GeoLocDataModule(str(three_regions), split_fractions=(0.34, 0.33, 0.33), batch_size=2)
    parts = dm.split_of_regions()
    regions = {k: {Sequence.open(p).region for p in v} for k, v in parts.items()}
    assert all(len(r) == 1 for r in regions.values())
    assert regions["train"].isdisjoint(regions["val"]) and regions["train"].isdisjoint(regions["test"])
    assert regions["val"].isdisjoint(regions["test"])
    assert sum(len(v) for v in parts.values()) == 6  # both conditions of a region stay together
    dm2 = GeoLocDataModule(str(three_regions), test_regions=["tuscany"], batch_size=2)
    p2 = dm2.split_of_regions()
    assert {Sequence.open(p).region for p in p2["test"]} == {"tuscany"}
    assert "tuscany" not in {Sequence.open(p).region for p in p2["train"] + p2["val"]}
    batch = next(iter(dm.train_dataloader()))
    assert batch["query"].shape[0] == 2


def test_world_generated_on_first_use_then_loaded_by_workers(tmp_path):
    """Generation renders (here, and in earlier tests of this process); workers must still open their own
    EGL context without hanging (they are spawned: a forked one inherits the GL driver threads)."""
    dm = GeoLocDataModule(
        root=str(tmp_path / "world"),
        synthesize_if_missing=True,
        synth=dict(regions="swiss_midland,tuscany,iowa_grid", conditions="sunny", altitudes_m=[200], frames=2,
                   width=64, height=48, map_size_m=512, dsm_res_m=4.0, ortho_res_m=2.0, vehicles=0, people=0),
        test_regions=["iowa_grid"], batch_size=2, num_workers=1, persistent_workers=False,
    )  # fmt: skip
    dm.prepare_data()
    assert len(find_sequences(tmp_path / "world")) == 3
    dm.setup("fit")
    loader = dm.train_dataloader()
    loader.timeout = 120  # a deadlocked worker fails the test instead of hanging it
    batch = next(iter(loader))
    assert batch["reference_depth"].shape[-2:] == (48, 64) and torch.all(torch.isfinite(batch["T_cw"]))
