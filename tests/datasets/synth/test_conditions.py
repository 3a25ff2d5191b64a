"""Conditions: the fog formula against a per-pixel computation, determinism, and what each condition does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from datasets.synth.conditions import (
    CONDITIONS,
    KOSCHMIEDER,
    ConditionState,
    apply_condition,
    fog,
    ray_distance,
    sample_condition,
    sky_elevation,
    to_infrared,
)
from datasets.synth.flights import Trajectory
from uavloc.errors import ConfigError
from uavloc.geometry import PinholeCamera

CAM = PinholeCamera(40, 30, 35.0, 36.0, 19.2, 14.7)


def _scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    depth = rng.uniform(50, 3000, (30, 40)).astype(np.float32)
    depth[:5] = 0.0  # sky rows
    traj = Trajectory(
        np.zeros(1), np.array([[0.0, 0.0, 300.0]]), np.zeros(1), np.radians([30.0]), np.zeros(1)
    )
    return rgb, depth, traj.T_cw()[0]


def test_fog_matches_an_independent_per_pixel_computation():
    rgb, depth, _ = _scene()
    J = rgb.astype(np.float32) / 255
    A = np.array([0.8, 0.81, 0.83], np.float32)
    visibility = 600.0
    beta = KOSCHMIEDER / visibility
    got = fog(J, ray_distance(depth, CAM), beta, A)
    for r in range(0, 30, 3):
        for c in range(0, 40, 4):
            z = float(depth[r, c])
            if z <= 0:
                expect = A  # sky: t = 0
            else:
                x, y = (c - CAM.cx) / CAM.fx, (r - CAM.cy) / CAM.fy
                d = z * math.sqrt(x * x + y * y + 1.0)  # distance along the ray
                t = math.exp(-beta * d)
                expect = J[r, c] * t + A * (1 - t)
            np.testing.assert_allclose(got[r, c], expect, rtol=1e-5, atol=1e-6)
    # at the visibility distance the contrast is 2 %
    assert math.isclose(math.exp(-beta * visibility), 0.02, rel_tol=1e-3)


def test_conditions_are_seeded_and_distinct():
    rgb, depth, T = _scene()
    outs = {}
    for name in CONDITIONS:
        st = sample_condition(name, np.random.default_rng(1))
        a = apply_condition(st, rgb, depth, CAM, T, np.random.default_rng(2), emission=rgb // 4)
        b = apply_condition(st, rgb, depth, CAM, T, np.random.default_rng(2), emission=rgb // 4)
        assert a.dtype == np.uint8 and a.shape == rgb.shape
        assert np.array_equal(a, b), name
        outs[name] = a
    assert len({o.tobytes() for o in outs.values()}) == len(CONDITIONS)
    ground = depth > 0
    assert outs["night"][ground].mean() < 0.5 * outs["sunny"][ground].mean()
    assert outs["fog"][ground].std() < outs["sunny"][ground].std()  # fog flattens contrast
    assert outs["snow"][ground].mean() > outs["sunny"][ground].mean()
    with pytest.raises(ConfigError, match="unknown condition 'hail'"):
        sample_condition("hail", np.random.default_rng(0))


def test_sky_is_painted_by_ray_elevation():
    rgb, depth, T = _scene()
    el = sky_elevation(CAM, T)
    assert el[0].mean() > el[-1].mean()  # image top looks higher up
    st = ConditionState("t", visibility_m=1e9, noise_read=0.0, noise_shot=0.0)
    out = apply_condition(st, rgb, depth, CAM, T, np.random.default_rng(0))
    assert np.all(out[:5, :, 2] > out[:5, :, 0])  # blue sky where nothing was drawn


def test_night_adds_the_emission_render():
    rgb, depth, T = _scene()
    st = sample_condition("night", np.random.default_rng(0))
    dark = apply_condition(st, rgb, depth, CAM, T, np.random.default_rng(0), emission=np.zeros_like(rgb))
    lit = apply_condition(st, rgb, depth, CAM, T, np.random.default_rng(0), emission=np.full_like(rgb, 200))
    assert lit[5:].mean() > dark[5:].mean() + 50


def test_infrared_is_grey_with_a_cold_sky():
    rgb, depth, _ = _scene()
    ir = to_infrared(rgb, np.random.default_rng(0), depth=depth)
    assert (
        ir.dtype == np.uint8
        and np.array_equal(ir[..., 0], ir[..., 1])
        and np.array_equal(ir[..., 1], ir[..., 2])
    )
    assert ir[:5].mean() < ir[5:].mean()
