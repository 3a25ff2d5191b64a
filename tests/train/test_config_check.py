"""Config mistakes become one-line errors naming the key and the fix."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from train.config_check import check_factories, check_targets, resolve_or_explain
from uavloc.errors import ConfigError


def test_unknown_key_suggests_the_right_one():
    cfg = OmegaConf.create({"trainer": {"_target_": "pytorch_lightning.Trainer", "max_epoch": 3}})
    with pytest.raises(
        ConfigError, match=r"unknown config key 'trainer.max_epoch'.*did you mean 'trainer.max_epochs'"
    ):
        check_targets(cfg)


def test_nested_targets_are_checked():
    cfg = OmegaConf.create(
        {
            "model": {
                "_target_": "train.tasks.segmap.SegMapTask",
                "optimizer": {"_target_": "torch.optim.Adam", "_partial_": True},
                "net": {"_target_": "models.segmap.SegMapNet", "n_clases": 3},
            }
        }
    )
    with pytest.raises(ConfigError, match=r"'model.net.n_clases'.*'model.net.n_classes'"):
        check_targets(cfg)


def test_missing_required_argument_and_partial_is_exempt():
    with pytest.raises(ConfigError, match=r"missing config key 'net.n_classes'"):
        check_targets(OmegaConf.create({"net": {"_target_": "models.segmap.SegMapNet"}}))
    check_targets(OmegaConf.create({"opt": {"_target_": "torch.optim.Adam", "_partial_": True, "lr": 0.1}}))


def test_bad_target_and_missing_value():
    with pytest.raises(ConfigError, match=r"cannot import 'torch.optim.Adamm'"):
        check_targets(OmegaConf.create({"opt": {"_target_": "torch.optim.Adamm"}}))
    with pytest.raises(ConfigError, match=r"'data.root' has no value"):
        resolve_or_explain(OmegaConf.create({"data": {"root": "???"}}))


def test_a_brace_expanded_scheduler_string_is_refused_and_null_or_a_node_pass():
    with pytest.raises(ConfigError, match=r"model.scheduler='T_max:60' is not a config node.*quote"):
        check_factories(OmegaConf.create({"model": {"scheduler": "T_max:60"}}))
    with pytest.raises(ConfigError, match=r"model.optimizer=.*is not a config node"):
        check_factories(OmegaConf.create({"model": {"optimizer": ["a", "b"]}}))
    check_factories(
        OmegaConf.create({"model": {"scheduler": None, "optimizer": {"_target_": "torch.optim.Adam"}}})
    )
    check_factories(OmegaConf.create({"trainer": {}}))  # no model yet: require_experiment reports that
