"""Session fixtures: one tiny region and one tiny generated world, shared read-only by the tests."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from .helpers import TINY_WORLD, tiny_job, tiny_town_spec


@pytest.fixture(scope="session")
def tiny_region():
    from datasets.synth.world.region import generate_region

    return generate_region(tiny_town_spec(), 1, replace(TINY_WORLD, size_m=None))


@pytest.fixture(scope="session")
def tiny_world_out(tmp_path_factory) -> Path:
    """One generated tiny job (maps + 2 condition sequences of 4 frames), shared read-only."""
    from datasets.synth.generate import run_world

    out = tmp_path_factory.mktemp("world") / "out"
    run_world(tiny_job(out), log=lambda *a: None)
    return out
