"""What every family's LightningModule shares: optimiser/scheduler from config, logging, checkpoint provenance."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import pytorch_lightning as pl
import torch
from torch import nn

import uavloc
from train.provenance import git_commit
from uavloc.errors import ConfigError


class BaseTask(pl.LightningModule):
    """Wires a plain ``nn.Module`` (``net``) into Lightning.

    ``optimizer`` and ``scheduler`` are partial constructors from Hydra (``_partial_: true``), so
    every number lives in the config. Neither they nor the network object are stored as
    hyperparameters (checkpoints stay loadable with ``weights_only=True``): the checkpoint keeps the
    resolved config under ``uavloc`` instead, and ``train.checkpoint`` rebuilds the task from it.
    """

    family: str = ""

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "epoch",
        scheduler_monitor: str | None = None,
        compile: bool = False,
    ):
        super().__init__()
        self.save_hyperparameters(logger=False, ignore=["net", "optimizer", "scheduler"])
        self.net = torch.compile(net) if compile else net
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        self.run_config: dict[str, Any] | None = None  # set by train.run; saved into checkpoints
        if hasattr(net, "example_inputs"):
            self.example_input_array = net.example_inputs()

    @property
    def plain_net(self) -> nn.Module:
        """The network without a ``torch.compile`` wrapper (for export and state dicts)."""
        return getattr(self.net, "_orig_mod", self.net)

    def forward(self, *inputs: torch.Tensor) -> Any:
        return self.net(*inputs)

    def configure_optimizers(self) -> Any:
        params = [p for p in self.parameters() if p.requires_grad]
        optimizer = self.optimizer_factory(params=params)
        if self.scheduler_factory is None:
            return optimizer
        return {"optimizer": optimizer, "lr_scheduler": self.scheduler_config(optimizer)}

    def scheduler_config(self, optimizer: torch.optim.Optimizer) -> dict[str, Any]:
        """Lightning's ``lr_scheduler`` dict for ``model.scheduler`` on ``optimizer`` (every task's
        one way to build it). A schedule whose signature asks for ``total_steps`` or
        ``steps_per_epoch`` (``train.schedulers.warmup_cosine``, ``train.tasks.instseg.warmup_multistep``)
        gets them from the trainer, which alone knows them, and is stepped per optimiser step."""
        interval = self.hparams.scheduler_interval
        func = getattr(self.scheduler_factory, "func", self.scheduler_factory)  # a Hydra partial's target
        wanted = inspect.signature(func).parameters
        given = getattr(self.scheduler_factory, "keywords", {})
        kwargs: dict[str, int] = {}
        for name in ("total_steps", "steps_per_epoch"):
            if name not in wanted or name in given:
                continue
            total = self.trainer.estimated_stepping_batches
            if not math.isfinite(total):
                raise ConfigError(
                    f"model.scheduler={func.__name__} counts the run's steps; set "
                    "trainer.max_epochs or trainer.max_steps (a run bounded only by max_time has no step count)"
                )
            per_epoch = name == "steps_per_epoch"
            kwargs[name] = self._optimizer_steps_per_epoch(func.__name__) if per_epoch else int(total)
            interval = "step"
        config: dict[str, Any] = {"scheduler": self.scheduler_factory(optimizer=optimizer, **kwargs),
                                  "interval": interval}  # fmt: skip
        if self.hparams.scheduler_monitor:
            config["monitor"] = self.hparams.scheduler_monitor
        return config

    def _optimizer_steps_per_epoch(self, schedule: str) -> int:
        """Optimiser steps in one training epoch on this rank: the trainer's batch count (after
        ``limit_train_batches`` and the distributed sampler) over ``accumulate_grad_batches``.
        Total steps / ``max_epochs`` would be wrong whenever ``max_steps`` ends the run first
        (or alone, with ``max_epochs=-1``)."""
        if self.trainer.train_dataloader is None:  # estimated_stepping_batches skips this when max_epochs=-1
            self.trainer.fit_loop.setup_data()
        batches = self.trainer.num_training_batches
        if not math.isfinite(batches):
            raise ConfigError(
                f"model.scheduler={schedule} counts steps per epoch, but the training loader has no "
                "length (an iterable dataset); give it a __len__ or use a schedule without steps_per_epoch"
            )
        return max(math.ceil(int(batches) / max(int(self.trainer.accumulate_grad_batches), 1)), 1)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["uavloc"] = {
            "family": self.family,
            "uavloc_version": uavloc.__version__,
            "git_commit": git_commit(),
            "config": self.run_config,
        }

    def log_dict_prefixed(self, prefix: str, values: dict[str, torch.Tensor | float], **kwargs: Any) -> None:
        """Log ``{prefix}/{name}`` for every entry (``prefix`` is train, val or test)."""
        self.log_dict({f"{prefix}/{k}": v for k, v in values.items()}, **kwargs)
