"""Callbacks every experiment can use; ``configs/callbacks/default.yaml`` selects them."""

from train.callbacks.epoch_seed import EpochSeed
from train.callbacks.eval_plots import EvalPlots
from train.callbacks.rank_consistency import RankConsistencyCheck

__all__ = ["EpochSeed", "EvalPlots", "RankConsistencyCheck"]
