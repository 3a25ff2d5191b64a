"""Check after training that every DDP rank holds the same weights, and record it.

DDP keeps parameters in step by all-reducing gradients; a rank that diverges (a non-synchronised
buffer, a rank-dependent code path) shows up here as a checksum mismatch instead of silently
exporting rank 0's model.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytorch_lightning as pl
import torch

from uavloc.io_atomic import write_json_atomic

log = logging.getLogger(__name__)


def state_checksum(module: torch.nn.Module) -> torch.Tensor:
    """Two float64 numbers summarising every parameter and floating buffer (sum and position-weighted sum)."""
    total = torch.zeros(2, dtype=torch.float64)
    for tensor in list(module.parameters()) + [b for b in module.buffers() if b.is_floating_point()]:
        flat = tensor.detach().flatten().double().cpu()
        weights = torch.linspace(1.0, 2.0, flat.numel(), dtype=torch.float64)
        total += torch.stack([flat.sum(), (flat * weights).sum()])
    return total


class RankConsistencyCheck(pl.Callback):
    """On ``fit`` end, gathers each rank's checksum; writes ``rank_checksums.json``; raises on mismatch."""

    def __init__(self, output_dir: str | None = None, rtol: float = 1e-9):
        self.output_dir = Path(output_dir) if output_dir else None
        self.rtol = rtol

    def on_fit_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        checksum = state_checksum(pl_module).to(pl_module.device)
        gathered = trainer.strategy.all_gather(checksum).reshape(-1, 2).cpu()
        reference = gathered[0]
        agree = bool(torch.allclose(gathered, reference.expand_as(gathered), rtol=self.rtol, atol=0.0))
        if trainer.is_global_zero and self.output_dir is not None:
            write_json_atomic(
                self.output_dir / "rank_checksums.json",
                {"world_size": trainer.world_size, "checksums": gathered.tolist(), "agree": agree},
            )
        if not agree:
            raise RuntimeError(f"DDP ranks disagree on the weights after training: {gathered.tolist()}")
        if trainer.world_size > 1:
            log.info("all %d ranks hold identical weights", trainer.world_size)
