"""Exponential moving average of the weights for any family (``callbacks=ema``).

Lightning's ``WeightAveraging`` keeps the average, swaps it in for validation and writes it as the
checkpoint's ``state_dict`` (so ``best.ckpt``, ``python -m train.eval`` and ``python -m export`` all
use it), keeping the raw weights under ``current_model_state`` for resume. Two things its
``EMAWeightAveraging`` does wrong for us, hence this class:

- a constant decay: the first update copies the random initial weights, and at 0.999 they still
  weigh 0.999**n after n steps (25 % after 1400 steps, where a LandNet validated on that average
  at epoch 7 was 590 m off, against 79 m for its raw weights). Here the decay warms up as in timm's ModelEmaV3,
  ``min(decay, 1 - (1 + n) ** -warmup_power)``, so the average's memory grows with the run.
- when ``trainer.test(ckpt_path=best)`` runs after ``fit`` (our ``test=true``), its
  ``on_load_checkpoint`` loads the raw weights back, so the test scored weights that no exported
  file holds. Here only a resumed ``fit`` restores them.
"""

from __future__ import annotations

from typing import Any

import pytorch_lightning as pl
import torch
from pytorch_lightning.callbacks import WeightAveraging
from pytorch_lightning.trainer.states import TrainerFn

from uavloc.errors import ConfigError


def ema_decay(decay: float, warmup_power: float | None, n: int) -> float:
    """The decay of the ``n``-th update (n >= 1) after the first, which copies."""
    if warmup_power is None:
        return decay
    return min(decay, 1.0 - (1.0 + n) ** -warmup_power)


class EMAWeights(WeightAveraging):
    """``avg = d * avg + (1 - d) * w`` every ``update_every_n_steps`` optimizer steps; see the module docstring.

    Integer buffers (BatchNorm's step count) are copied, not averaged.
    """

    def __init__(
        self,
        decay: float = 0.999,
        warmup_power: float | None = 0.75,
        update_every_n_steps: int = 1,
        update_starting_at_step: int = 0,
    ):
        if not 0.0 < float(decay) < 1.0:
            raise ConfigError(f"callbacks.ema.decay={decay}: must be in (0, 1), e.g. 0.999")
        if warmup_power is not None and not float(warmup_power) > 0.0:
            raise ConfigError(
                f"callbacks.ema.warmup_power={warmup_power}: must be > 0 (0.75; null: constant decay)"
            )
        if int(update_every_n_steps) < 1:
            raise ConfigError(f"callbacks.ema.update_every_n_steps={update_every_n_steps}: must be >= 1")
        self.decay = float(decay)
        self.warmup_power = None if warmup_power is None else float(warmup_power)
        self.update_every_n_steps = int(update_every_n_steps)
        self.update_starting_at_step = int(update_starting_at_step)
        # use_buffers: Lightning's swap exchanges buffers too, so they must be averaged (or copied).
        super().__init__(use_buffers=True, multi_avg_fn=self._update)

    @torch.no_grad()
    def _update(
        self, averaged: list[torch.Tensor], current: list[torch.Tensor], n_averaged: torch.Tensor
    ) -> None:
        if averaged[0].is_floating_point():  # AveragedModel groups the tensors by dtype
            weight = 1.0 - ema_decay(self.decay, self.warmup_power, int(n_averaged))
            torch._foreach_lerp_(averaged, current, weight)
        else:
            torch._foreach_copy_(averaged, current)

    def should_update(self, step_idx: int | None = None, epoch_idx: int | None = None) -> bool:
        return (
            step_idx is not None
            and step_idx >= self.update_starting_at_step
            and (step_idx - self.update_starting_at_step) % self.update_every_n_steps == 0
        )

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if getattr(pl_module, "ema_net", None) is not None:
            raise ConfigError(
                "callbacks=ema with a model that keeps its own EMA (model.ema=true): "
                "drop callbacks=ema or set model.ema=false"
            )
        super().setup(trainer, pl_module, stage)

    def on_load_checkpoint(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        # Outside a resumed fit the averaged state_dict Lightning just loaded is what should run.
        if trainer.state.fn != TrainerFn.FITTING:
            return
        super().on_load_checkpoint(trainer, pl_module, checkpoint)
