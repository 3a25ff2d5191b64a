"""The fused numba kernel against the vectorised numpy path it replaces (float32 runtime inputs)."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.geometry.se3 import se3_exp
from uavloc.localization.jngo import JNGO, LevelMaps
from uavloc.localization.kernels import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")


def _level(rng, fused, H=40, W=56, C=8, N=120):
    f = rng.random((H, W, C), dtype=np.float32)
    f /= np.linalg.norm(f, axis=-1, keepdims=True)
    c = rng.random((H, W), dtype=np.float32)
    ref = rng.random((N, C), dtype=np.float32)
    return LevelMaps(
        f, c, ref, rng.random(N, dtype=np.float32), np.array([40.0, 40.0, 27.5, 19.5]), fused=fused
    )


def test_jngo_reaches_the_same_pose_with_either_path():
    rng = np.random.default_rng(2)
    anchors = np.c_[rng.uniform(-30, 30, (120, 2)), np.zeros(120)].astype(np.float32)
    T_down = np.diag([1.0, -1.0, -1.0, 1.0])  # nadir camera 60 m above the anchors' plane
    T_down[2, 3] = 60.0
    T = se3_exp(rng.normal(0, 0.01, (4, 6))) @ T_down
    lm = JNGO(iterations=(2, 2, 2), keep_top_k=2)
    results = []
    for fused in (True, False):
        r = np.random.default_rng(3)
        levels = [_level(r, fused, 20, 28), _level(r, fused, 40, 56), _level(r, fused, 40, 56)]
        results.append(lm.run(levels, anchors, T))
    np.testing.assert_allclose(results[0].T_cw, results[1].T_cw, atol=1e-4)
    assert np.isfinite(results[0].cost) and abs(results[0].cost - results[1].cost) < 1e-5
    assert not np.allclose(results[0].T_cw, T[0])  # it did move


@pytest.mark.parametrize(("robust", "alpha"), [("l2", 0.0), ("huber", 0.0), ("cauchy", 0.0), ("barron", 1.0)])
@pytest.mark.parametrize("use_confidence", [True, False])
def test_normal_equations_and_cost_equal_the_numpy_path(robust, alpha, use_confidence):
    rng = np.random.default_rng(4)
    anchors = np.c_[rng.uniform(-40, 40, (120, 2)), rng.uniform(-3, 3, 120)].astype(np.float32)
    T_down = np.diag([1.0, -1.0, -1.0, 1.0])
    T_down[2, 3] = 50.0
    T = se3_exp(rng.normal(0, 0.05, (5, 6))) @ T_down  # some anchors fall outside the image
    lm = JNGO(robust=robust, robust_scale=0.3, robust_alpha=alpha, use_confidence=use_confidence)
    fused, plain = _level(np.random.default_rng(5), True), _level(np.random.default_rng(5), False)
    H1, g1 = lm.normal_equations(fused, anchors, T)
    H0, g0 = lm.normal_equations(plain, anchors, T)
    scale = np.abs(H0).max()
    np.testing.assert_allclose(H1, H0, atol=1e-5 * scale)
    np.testing.assert_allclose(g1, g0, atol=1e-5 * np.abs(g0).max())
    c1, f1 = lm.cost(fused, anchors, T)
    c0, f0 = lm.cost(plain, anchors, T)
    np.testing.assert_allclose(f1, f0)
    np.testing.assert_allclose(c1, c0, rtol=1e-5)
    assert 0.2 < f0.min() < 1.0  # the case covers anchors outside the image
