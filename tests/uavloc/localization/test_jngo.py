"""The runtime's numpy JNGO equals the training side's torch JNGO (two independent implementations)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from models.geometry import se3_exp
from models.lm import JNGO as TorchJNGO
from models.pose_sampling import recenter, rotation_aware_hypotheses
from tests.models.test_lm import make_problem
from uavloc.errors import InputError
from uavloc.localization.jngo import JNGO, LevelMaps


@pytest.fixture
def problem():
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    levels, anchors, T_true = make_problem(seed=2)
    _, anchors_c, (T_true_c,) = recenter(anchors, T_true[None])
    T0 = se3_exp(torch.tensor([0.02, -0.01, math.radians(5.0), 3.0, -2.0, 4.0])) @ T_true_c
    hyps = rotation_aware_hypotheses(T0, (0.0, -4.0, 4.0), (0.0, 2.0))
    np_levels = [
        LevelMaps(
            lv.query_features[0].permute(1, 2, 0).numpy(),
            lv.query_confidence[0, 0].numpy(),
            lv.ref_features[0].numpy(),
            lv.ref_confidence[0].numpy(),
            lv.intrinsics[0].numpy(),
        )
        for lv in levels
    ]
    yield levels, np_levels, anchors_c, hyps, T_true_c
    torch.set_default_dtype(previous)


def test_normal_equations_equal_torch(problem):
    levels, np_levels, anchors, hyps, _ = problem
    kw = dict(robust="huber", robust_scale=0.2)
    H_t, g_t = TorchJNGO(**kw).normal_equations(levels[1], anchors, hyps)
    H_n, g_n = JNGO(**kw).normal_equations(np_levels[1], anchors[0].numpy(), hyps[0].numpy())
    np.testing.assert_allclose(H_n, H_t[0].numpy(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g_n, g_t[0].numpy(), rtol=1e-9, atol=1e-12)


def test_full_run_equals_torch_and_converges(problem):
    levels, np_levels, anchors, hyps, T_true = problem
    kw = dict(iterations=(2, 3, 4), robust="cauchy", robust_scale=0.3, keep_top_k=2)
    torch_out = TorchJNGO(damping_init=1e-4, **kw)(levels, anchors, hyps)
    numpy_out = JNGO(damping=1e-4, **kw).run(np_levels, anchors[0].numpy(), hyps[0].numpy())
    np.testing.assert_allclose(numpy_out.T_cw, torch_out.T_cw[0].detach().numpy(), rtol=1e-8, atol=1e-8)
    assert numpy_out.cost == pytest.approx(torch_out.cost.item(), rel=1e-8)
    centre_err = np.linalg.norm(
        numpy_out.T_cw[:3, :3].T @ numpy_out.T_cw[:3, 3]
        - T_true[0, :3, :3].numpy().T @ T_true[0, :3, 3].numpy()
    )
    assert centre_err < 0.5


def test_bad_inputs(problem):
    _, np_levels, anchors, hyps, _ = problem
    with pytest.raises(InputError, match="levels"):
        JNGO().run(np_levels[:2], anchors[0].numpy(), hyps[0].numpy())
    bad = hyps[0].numpy().copy()
    bad[0, 0, 3] = np.nan
    with pytest.raises(InputError, match="finite"):
        JNGO().run(np_levels, anchors[0].numpy(), bad)
    with pytest.raises(InputError):
        JNGO(damping=0.0)


def test_admissible_keeps_the_answer_out_of_a_ruled_out_basin(problem):
    _, np_levels, anchors, hyps, _ = problem
    a, T0 = anchors[0].numpy(), hyps[0].numpy()
    # One iteration per level and no pruning: the hypotheses have not merged and their costs differ.
    lm = JNGO(iterations=(1, 1, 1), robust="cauchy", robust_scale=0.3, keep_top_k=len(T0))
    free = lm.run(np_levels, a, T0)
    assert free.admissible
    order = np.argsort(free.hypothesis_cost)
    assert free.hypothesis_cost[order[0]] < free.hypothesis_cost[order[1]]
    not_best = lambda T: np.abs(T - free.T_cw).max(axis=(1, 2)) > 1e-9  # noqa: E731
    ruled_out = lm.run(np_levels, a, T0, admissible=not_best)
    assert ruled_out.admissible
    np.testing.assert_allclose(ruled_out.T_cw, free.hypotheses[order[1]])  # the runner-up answers
    # Pruning to 2 after the coarse level keeps an admissible hypothesis that ranks 5th on cost.
    coarse_only = dict(iterations=(1, 0, 0), robust="cauchy", robust_scale=0.3)
    unpruned = JNGO(keep_top_k=len(T0), **coarse_only).run(np_levels, a, T0)
    target = unpruned.hypotheses[3]
    assert np.sum(unpruned.hypothesis_cost < unpruned.hypothesis_cost[3]) >= 2  # pruned without a gate

    def near_target(T):
        cos = (np.einsum("mij,ij->m", T[:, :3, :3], target[:3, :3]) - 1) / 2
        return (cos > np.cos(np.radians(0.1))) & (np.linalg.norm(T[:, :3, 3] - target[:3, 3], axis=1) < 1e-3)

    kept = JNGO(keep_top_k=2, **coarse_only).run(np_levels, a, T0, admissible=near_target)
    assert kept.admissible
    np.testing.assert_allclose(kept.T_cw, target)
    none = lm.run(np_levels, a, T0, admissible=lambda T: np.zeros(len(T), bool))
    assert not none.admissible
    np.testing.assert_allclose(none.T_cw, free.T_cw)  # still the lowest cost, flagged
