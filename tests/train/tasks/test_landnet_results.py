"""LandNet's test results: per-approach RMSEs that agree with testing each approach on its own."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytorch_lightning as pl
import torch

from tests.conftest import TINY_LANDNET_NET


def _test(task, dm, out_dir) -> dict:
    trainer = pl.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False,
                         enable_model_summary=False, default_root_dir=out_dir)  # fmt: skip
    trainer.test(task, datamodule=dm)
    return json.loads((out_dir / "landnet_results.json").read_text())


def test_per_approach_rmse_matches_each_approach_tested_alone(tiny_landing_root, tmp_path):
    from datasets.landing.dataset import LandingDataModule
    from models.landnet import LandNet
    from train.tasks.landnet import LandNetTask

    def module(test_approaches):
        return LandingDataModule(str(tiny_landing_root), image_size=(64, 64), test_approaches=test_approaches,
                                 eval_batch_size=3, num_workers=0)  # fmt: skip

    over = {k.split(".", 1)[1]: v for k, v in module(["approach_001"]).model_overrides().items()}
    torch.manual_seed(0)
    net = LandNet(**{**TINY_LANDNET_NET, **over})
    task = LandNetTask(net, functools.partial(torch.optim.AdamW, lr=1e-3), trajectory_plots=False)
    both = _test(task, module(["approach_000", "approach_002"]), tmp_path / "both")
    alone = _test(task, module(["approach_002"]), tmp_path / "alone")

    assert sorted(both["approaches"]) == ["approach_000", "approach_002"]
    for key in ("dx_m", "dy_m", "dz_m", "droll_deg", "dpitch_deg", "dyaw_deg", "frames"):
        assert np.isclose(both["approaches"]["approach_002"][key], alone["bands"]["all"][key], rtol=1e-6), key
    # the per-approach mean squares, weighted by frames, add up to the overall one
    per = both["approaches"].values()
    frames = sum(r["frames"] for r in per)
    assert frames == both["bands"]["all"]["frames"] == 8
    mean_square = sum(r["frames"] * r["dx_m"] ** 2 for r in per) / frames
    assert np.isclose(mean_square, both["bands"]["all"]["dx_m"] ** 2, rtol=1e-6)
