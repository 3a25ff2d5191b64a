"""Callbacks every experiment can use; ``configs/callbacks/default.yaml`` selects them."""

from train.callbacks.ema_weights import EMAWeights
from train.callbacks.eval_plots import EvalPlots
from train.callbacks.rank_consistency import RankConsistencyCheck
from train.callbacks.step_seed import StepSeed

__all__ = ["StepSeed", "EvalPlots", "RankConsistencyCheck", "EMAWeights"]
