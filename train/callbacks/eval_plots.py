"""Write the figures a task made during evaluation to TensorBoard and as PNG files."""

from __future__ import annotations

import logging
from pathlib import Path

import pytorch_lightning as pl

log = logging.getLogger(__name__)


class EvalPlots(pl.Callback):
    """Logs ``pl_module.eval_figures`` (name -> matplotlib Figure) after validation and test.

    Tasks fill ``eval_figures`` in their epoch-end hook; this runs in ``on_*_end``, after them.
    Test figures are also saved under ``<output_dir>/plots/``.
    """

    def __init__(self, output_dir: str | None = None, on_validation: bool = False):
        self.output_dir = Path(output_dir) if output_dir else None
        self.on_validation = on_validation

    def _emit(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        figures = getattr(pl_module, "eval_figures", None) or {}
        if not figures or not trainer.is_global_zero:
            return
        import matplotlib.pyplot as plt

        for name, figure in figures.items():
            for logger in trainer.loggers:
                experiment = getattr(logger, "experiment", None)
                if hasattr(experiment, "add_figure"):
                    experiment.add_figure(
                        f"{stage}/{name}", figure, global_step=trainer.global_step, close=False
                    )
            if self.output_dir is not None and stage == "test":
                path = self.output_dir / "plots" / f"{name}.png"
                path.parent.mkdir(parents=True, exist_ok=True)
                figure.savefig(path, dpi=110)
                log.info("wrote %s", path)
            plt.close(figure)
        pl_module.eval_figures = {}

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if self.on_validation and not trainer.sanity_checking:
            self._emit(trainer, pl_module, "val")

    def on_test_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._emit(trainer, pl_module, "test")
