"""Exponential moving average of the weights for any family (``callbacks=ema``).

Lightning's ``EMAWeightAveraging`` does the averaging, swaps the average in for validation and
writes it as the checkpoint's ``state_dict`` (so ``best.ckpt``, ``python -m train.eval`` and
``python -m export`` all use it), keeping the raw weights under ``current_model_state`` for resume.
One thing it does wrong for us: when ``trainer.test(ckpt_path=best)`` runs after ``fit`` (our
``test=true``), its ``on_load_checkpoint`` loads those raw weights back into the model, so the
test scores weights that no exported file holds. Here only a resumed ``fit`` restores them.
"""

from __future__ import annotations

from typing import Any

import pytorch_lightning as pl
from pytorch_lightning.callbacks import EMAWeightAveraging
from pytorch_lightning.trainer.states import TrainerFn

from uavloc.errors import ConfigError


class EMAWeights(EMAWeightAveraging):
    """EMA ``avg = decay * avg + (1 - decay) * w`` after every optimizer step; see the module docstring."""

    def __init__(
        self,
        decay: float = 0.999,
        update_every_n_steps: int = 1,
        update_starting_at_step: int | None = None,
    ):
        if not 0.0 < float(decay) < 1.0:
            raise ConfigError(f"callbacks.ema.decay={decay}: must be in (0, 1), e.g. 0.999")
        super().__init__(
            decay=float(decay),
            update_every_n_steps=int(update_every_n_steps),
            update_starting_at_step=update_starting_at_step,
            use_buffers=True,  # Lightning's swap exchanges buffers too, so they must be averaged
        )
        self.decay = float(decay)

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
