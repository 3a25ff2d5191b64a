"""LR schedules the torch schedulers cannot express from a config: warm-up then decay, per step.

torch's ``SequentialLR(LinearLR, CosineAnnealingLR)`` needs both inner schedulers built on the
optimizer, which a Hydra partial cannot do, and the step count is only known once the trainer has
the data (``trainer.estimated_stepping_batches``); ``BaseTask`` fills it in for ``warmup_cosine``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from uavloc.errors import ConfigError


def lr_lambda(
    kind: str, total_steps: int, warmup_steps: int, final_ratio: float, start: float
) -> Callable[[int], float]:
    """Step -> LR factor: linear warm-up from ``start``, then ``cosine`` or ``linear`` decay to ``final_ratio``."""
    if kind not in ("cosine", "linear", "constant"):
        raise ConfigError(f"model.lr_schedule={kind}: choose cosine, linear or constant")
    total = max(int(total_steps), 1)
    warm = min(int(warmup_steps), total // 2)

    def decay(step: int) -> float:
        t = min(step / total, 1.0)
        if kind == "cosine":
            return ((1 - math.cos(math.pi * t)) / 2) * (final_ratio - 1) + 1
        if kind == "linear":
            return (1 - t) * (1.0 - final_ratio) + final_ratio
        return 1.0

    def factor(step: int) -> float:
        if step < warm:
            return start + (decay(step) - start) * step / warm
        return decay(step)

    return factor


def warmup_cosine(
    optimizer: torch.optim.Optimizer,
    total_steps: int,
    warmup_steps: int = 500,
    final_ratio: float = 0.01,
    start: float = 0.0,
) -> torch.optim.lr_scheduler.LambdaLR:
    """Per-step schedule: linear warm-up from ``start`` x lr over ``warmup_steps`` (at most half the
    run), then cosine decay to ``final_ratio`` x lr at ``total_steps`` (the detector's schedule; the
    usual one for transformers, which AdamW at full lr from step 0 can derail)."""
    if warmup_steps < 0 or not 0 <= final_ratio <= 1 or not 0 <= start <= 1:
        raise ConfigError(
            f"model.scheduler: warmup_steps={warmup_steps}, final_ratio={final_ratio}, start={start}; "
            "need warmup_steps >= 0 and final_ratio, start in [0, 1]"
        )
    return torch.optim.lr_scheduler.LambdaLR(
        optimizer, lr_lambda("cosine", total_steps, warmup_steps, final_ratio, start)
    )
