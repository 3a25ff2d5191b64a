"""`run_cli`: user errors reach the shell as one line with status 2, however they were raised."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, Dataset

from train.run import run_cli
from uavloc.errors import DataError


class _CorruptFrames(Dataset):
    def __len__(self) -> int:
        return 4

    def __getitem__(self, i: int):
        raise DataError(f"/flight/images/{i:06d}.png: unreadable image")


def _exit_message(job, capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        run_cli(job, OmegaConf.create({}))
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_an_error_in_a_dataloader_worker_is_its_own_line(capsys):
    """torch re-raises a worker's DataError with the worker's traceback in the message."""
    err = _exit_message(lambda cfg: next(iter(DataLoader(_CorruptFrames(), num_workers=1))), capsys)
    assert err == "error: /flight/images/000000.png: unreadable image\n"


def test_an_error_in_the_main_process_is_unchanged(capsys):
    err = _exit_message(lambda cfg: next(iter(DataLoader(_CorruptFrames(), num_workers=0))), capsys)
    assert err == "error: /flight/images/000000.png: unreadable image\n"


def test_a_configured_constructors_value_error_names_the_node(capsys):
    cfg = OmegaConf.create(
        {"model": {"net": {"_target_": "models.posenet.PoseNet", "backbone": "resnet999"}}}
    )
    err = _exit_message(lambda _: instantiate(cfg.model), capsys)
    assert (
        err.startswith("error: model.net: backbone 'resnet999': choose one of resnet18")
        and err.count("\n") == 1
    )


def test_other_errors_keep_their_traceback():
    def job(cfg):
        raise RuntimeError("a bug, not a user error")

    with pytest.raises(RuntimeError, match="a bug"):
        run_cli(job, OmegaConf.create({}))
