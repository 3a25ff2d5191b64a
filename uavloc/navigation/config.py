"""Every number of the navigation pipeline, in one dataclass tree; loaded from JSON or YAML."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import ConfigError, InputError

from .descriptor_reuse import DescriptorReuseConfig
from .eskf import EkfNoise
from .maps import DESCRIPTOR_FRAMES
from .matching import MatchConfig
from .pnp import PnPConfig

__all__ = ["InitConfig", "NavigationConfig", "load_navigation_config", "parse_overrides"]


@dataclass(frozen=True)
class InitConfig:
    """Initial 1-sigma uncertainties of the EKF (m, m/s, deg, m/s^2, deg/s)."""

    sigma_p_m: float = 0.05
    sigma_v_m_s: float = 0.05
    sigma_theta_deg: float = 1.0
    sigma_ba_m_s2: float = 0.2
    sigma_bg_deg_s: float = 1.0


@dataclass(frozen=True)
class NavigationConfig:
    """The segment-EKF pipeline. ``landmark_sigma_m``: noise of one matched centroid (position-only
    update); ``pose_sigma_floor_*``: lower bounds on the PnP pose noise (segment centres are coarse);
    ``frame_latency_s``: capture-to-result delay of the visual front end (applied with replay)."""

    noise: EkfNoise = field(default_factory=lambda: EkfNoise(inflation=5.0))
    init: InitConfig = field(default_factory=InitConfig)
    gate_probability: float = 0.999
    buffer_s: float = 1.0
    frame_latency_s: float = 0.0
    gravity_m_s2: float = 9.81
    match: MatchConfig = field(default_factory=MatchConfig)
    pnp: PnPConfig = field(default_factory=PnPConfig)
    landmark_sigma_m: float = 0.15
    pose_sigma_floor_m: float = 0.05
    pose_sigma_floor_deg: float = 1.0
    use_pnp: bool = True
    max_centroid_sigma: float = 3.0  # match gate grows to this many sigma of the predicted position
    # "nn": align each matched local segment to its map segment's points (translation-only nearest-
    # neighbour fit) so partial views do not shift the centroid; "none": raw centroids (the thesis).
    centroid_refinement: str = "nn"
    refine_iterations: int = 4
    refine_max_nn_m: float = 0.25
    refine_min_points: int = 10
    refine_max_points: int = 150  # local points used per segment fit (evenly strided subsample)
    # Shape check of each match before it updates the filter: the fraction of the local segment's
    # points whose nearest map point (within refine_max_nn_m, after the fit) lies on the matched map
    # segment. A bled or wrong mask has a low overlap and a centroid metres off, yet passes the
    # Mahalanobis gate once the predicted covariance has grown (benchmarks/navigation_indoor.py); 0 = off.
    min_overlap: float = 0.4
    # A frame with a single match has nothing to cross-check it (no geometric consistency, no PnP);
    # once the predicted position sigma exceeds this, the widened gates would accept a wrong one, so
    # it is skipped (benchmarks/navigation_indoor.py: the stride-8 segmenter's eigen row, 2.95 -> 0.80 m).
    lone_match_max_sigma_m: float = 2.0
    # A centroid update from fewer matched segments than this corrects position and velocity only
    # (a Schmidt "consider" update: attitude and biases keep their estimates and covariance); 1 = every
    # update corrects the full state (default). 3 helped offline and stopped one divergence, but made
    # most real-time runs worse: docs/navigation.md, "Lone matches".
    full_state_min_matches: int = 1
    # Building structure (walls, pillars, floors): its segments are not matched as landmarks; the
    # frame's structure points are fitted to the map's structure surface (point to plane), a position
    # update along the directions the fit pins (structure.py, docs/navigation.md "Structure").
    # structure_classes are looked up in the map's class names (meta "class_names"); structure_labels
    # (class ids) wins when given. Neither found: structure segments are matched like any other.
    structure_classes: tuple[str, ...] = ("Building",)
    structure_labels: tuple[int, ...] = ()
    structure_sigma_m: float = 0.2  # offset noise along a direction as constrained as a compact object's
    structure_min_information: float = 0.01  # cap on how little a direction may be pinned (1/3 = isotropic)
    structure_max_points: int = 300  # frame points used in the fit (evenly strided subsample)
    # frame points farther (camera z) are left out: depth noise grows as z^2
    structure_max_range_m: float = 5.0
    # depth noise of the sensor, sigma = k z^2 (m; structured light ~0.002): the fit weighs each point
    # by 1 / (sigma^2 + structure_voxel_m^2), so near surfaces count more than far, noisy ones
    structure_depth_noise_per_m2: float = 0.002
    # the restarts that measure the information: fewer iterations than the fit, which runs on the
    # IMU's thread in real time (docs/navigation.md "Structure")
    structure_probe_iterations: int = 2
    structure_min_overlap: float = 0.5  # fraction that must land on the surface after the fit, else skipped
    # a frame with structure but no matched object corrects position and velocity only: a translation
    # fit over points spread across the view says little about the attitude, and letting it tilt the
    # filter cost room 0 of the benchmark 0.134 -> 0.230 m, oracle (docs/navigation.md "Structure")
    structure_alone_corrects_attitude: bool = False
    structure_voxel_m: float = 0.05  # the map's structure points averaged per voxel
    structure_normal_k: int = 20  # neighbours of a map point for its normal
    structure_max_curvature: float = 0.15  # flatter neighbourhoods only (surface variation; 1/3 = a blob)
    # The live front end (run_realtime, `uavloc navigate --realtime`). fill_dropped_frames: a frame
    # the segmenter has no time for is not dropped; it gets the last segmented frame's structure masks
    # (eroded by reused_mask_erode_px) on its own depth, for the structure fit (run_realtime(fill=)).
    # segment_every: the segmenter on one frame in that many, the same reuse on the others (1 = all).
    fill_dropped_frames: bool = False
    segment_every: int = 1
    reused_mask_erode_px: int = 0
    # 2D point of PnP: "projected_centroid" (the observed centroid, consistent with the refined 3D
    # point) or "mask_centre" (the thesis: mask centre against the map centroid)
    pnp_image_point: str = "projected_centroid"
    # A segment keeps a recent frame's descriptor while its view barely changed (descriptor_reuse.py):
    # the SegMap CNN is the front end's largest cost per frame after the segmenter. Off by default.
    descriptor_reuse: DescriptorReuseConfig = field(default_factory=DescriptorReuseConfig)
    # Orientation of the points a descriptor model sees (maps.descriptor_rotation): "world" rotates
    # them with the predicted attitude, as SegMap's z-up training segments are; "camera" leaves them.
    descriptor_frame: str = "world"

    def __post_init__(self) -> None:
        try:
            labels = tuple(int(x) for x in np.atleast_1d(np.asarray(self.structure_labels)))
        except (TypeError, ValueError):
            raise ConfigError(
                f"structure_labels={self.structure_labels!r}: a list of class ids, e.g. [1]"
            ) from None
        object.__setattr__(self, "structure_labels", labels)
        if isinstance(self.structure_classes, str):
            raise ConfigError(
                f"structure_classes={self.structure_classes!r}: a list of class names, e.g. [Building]"
            )
        object.__setattr__(self, "structure_classes", tuple(str(c) for c in self.structure_classes))
        if not (self.structure_sigma_m > 0 and 0 < self.structure_min_information <= 1 / 3):
            raise ConfigError(
                f"structure_sigma_m={self.structure_sigma_m}, structure_min_information="
                f"{self.structure_min_information}: need sigma > 0 and 0 < information <= 1/3"
            )
        if self.descriptor_frame not in DESCRIPTOR_FRAMES:
            raise ConfigError(
                f"descriptor_frame={self.descriptor_frame!r}: choose one of {', '.join(DESCRIPTOR_FRAMES)}"
            )
        if int(self.segment_every) < 1 or int(self.reused_mask_erode_px) < 0:
            raise ConfigError(
                f"segment_every={self.segment_every}, reused_mask_erode_px={self.reused_mask_erode_px}: "
                "need segment_every >= 1 (1 = every frame) and erosion >= 0 px"
            )
        if self.centroid_refinement not in ("nn", "none"):
            raise ConfigError(f"centroid_refinement={self.centroid_refinement!r}: choose 'nn' or 'none'")
        if int(self.full_state_min_matches) != self.full_state_min_matches or self.full_state_min_matches < 1:
            raise ConfigError(
                f"full_state_min_matches={self.full_state_min_matches}: an integer >= 1 (1: every update corrects all)"
            )
        if not 0.0 <= self.min_overlap <= 1.0:
            raise ConfigError(f"min_overlap={self.min_overlap}: a fraction in [0, 1] (0 disables the check)")
        if self.pnp_image_point not in ("projected_centroid", "mask_centre"):
            raise ConfigError(
                f"pnp_image_point={self.pnp_image_point!r}: choose 'projected_centroid' or 'mask_centre'"
            )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def structure_ids(self, class_names: list[str] | None) -> tuple[int, ...]:
        """The class ids treated as structure: ``structure_labels``, else ``structure_classes`` found
        (case-insensitively) in ``class_names``."""
        if self.structure_labels or not class_names:
            return self.structure_labels
        wanted = {c.lower() for c in self.structure_classes}
        return tuple(i for i, name in enumerate(class_names) if str(name).lower() in wanted)


def _build(cls, data: dict[str, Any], where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in fields:
            raise ConfigError(
                f"unknown navigation config key '{where}{key}'; valid: {', '.join(sorted(fields))}"
            )
        sub = {"noise": EkfNoise, "init": InitConfig, "match": MatchConfig, "pnp": PnPConfig,
               "descriptor_reuse": DescriptorReuseConfig}.get(key)  # fmt: skip
        kwargs[key] = _build(sub, value, f"{where}{key}.") if sub and cls is NavigationConfig else value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"navigation config {where or 'root'}: {exc}") from None


def parse_overrides(items: list[str], flag: str = "--set") -> dict[str, Any]:
    """``KEY=VALUE`` command-line items as ``load_navigation_config`` overrides (VALUE as JSON, else text)."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"{flag} {item!r}: use KEY=VALUE, e.g. {flag} match.k=3")
        k, v = item.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def load_navigation_config(
    path: str | os.PathLike | None = None,
    overrides: dict[str, Any] | None = None,
    base: NavigationConfig | None = None,
) -> NavigationConfig:
    """``base`` (default: the defaults), updated by a JSON/YAML file and then by ``{"a.b": value}`` overrides."""
    data: dict[str, Any] = base.to_dict() if base is not None else {}
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"{path}: no such navigation config file")
        text = path.read_text()
        if path.suffix in (".yaml", ".yml"):
            try:
                import yaml
            except ImportError:
                raise ConfigError(
                    f"{path}: reading YAML needs PyYAML (pip install pyyaml), or pass JSON"
                ) from None
            loaded = yaml.safe_load(text) or {}
        else:
            try:
                loaded = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ConfigError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: expected a mapping, got {type(loaded).__name__}")
        _merge(data, loaded)
    for key, value in (overrides or {}).items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return _build(NavigationConfig, data, "")


def _merge(into: dict[str, Any], update: dict[str, Any]) -> None:
    """Nested-dict update: a file's ``match: {k: 3}`` changes k and keeps the base's other match keys."""
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value
