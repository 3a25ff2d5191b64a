"""Constant-velocity extrapolation on SE(3)."""

from __future__ import annotations

import numpy as np

from uavloc.geometry.se3 import se3_exp
from uavloc.localization.motion import ConstantVelocity


def test_constant_twist_is_extrapolated_exactly():
    xi = np.array([0.01, -0.02, 0.03, 1.5, -0.5, 0.2])  # per 0.1 s
    T0 = se3_exp(np.array([0.2, 0.1, -0.3, 10.0, 20.0, 300.0]))
    model = ConstantVelocity()
    model.update(0.0, T0)
    np.testing.assert_allclose(model.predict(0.1), T0)  # one pose: hold it
    model.update(0.1, se3_exp(xi) @ T0)
    expected = se3_exp(2.5 * xi) @ se3_exp(xi) @ T0
    np.testing.assert_allclose(model.predict(0.35), expected, atol=1e-9)


def test_long_gap_holds_the_last_pose():
    T0 = se3_exp(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 100.0]))
    T1 = se3_exp(np.array([0.0, 0.0, 0.1, 5.0, 0.0, 0.0])) @ T0
    model = ConstantVelocity(max_gap_s=1.0)
    model.update(0.0, T0)
    model.update(0.1, T1)
    np.testing.assert_allclose(model.predict(5.0), T1)
