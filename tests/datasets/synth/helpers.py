"""Tiny procedural worlds and jobs for the synthetic-world tests (seconds on a CPU)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from datasets.synth.generate import CameraConfig, WorldJob
from datasets.synth.targets import TargetConfig
from datasets.synth.world.ortho import OrthoConfig
from datasets.synth.world.region import WorldConfig
from datasets.synth.world.regions import region_spec

TINY_WORLD = WorldConfig(
    dsm_res_m=4.0, size_m=(384.0, 384.0), ortho=OrthoConfig(res_m=1.0, band_rows=128, margin_m=32)
)


def tiny_town_spec(name: str = "swiss_midland"):
    """A region spec whose towns fit a 512 m map (so tests see buildings)."""
    return replace(
        region_spec(name),
        size_m=(512.0, 512.0),
        towns=1,
        town_radius_m=(110.0, 130.0),
        rivers=1,
        farmsteads=2,
    )


def tiny_job(out: Path, **kw) -> WorldJob:
    base = dict(
        regions=("swiss_midland",),
        conditions=("sunny", "fog"),
        altitudes_m=(120.0,),
        frames=4,
        seed=3,
        camera=CameraConfig(96, 72, 60.0),
        world=TINY_WORLD,
        targets=TargetConfig(vehicles=2, trucks=0, people=1, near_m=300.0),
        centre_spread=0.0,
    )
    base.update(kw)
    return WorldJob(str(out), **base)
