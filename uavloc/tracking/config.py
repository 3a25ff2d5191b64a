"""Tracker settings: dataclasses with the defaults, loadable from YAML (``uavloc/tracking/*.yaml``).

The defaults follow the Ultralytics ``bytetrack.yaml`` / ``botsort.yaml`` thresholds the paper ran,
with no minimum-area or aspect-ratio filter (those drop the few-pixel targets this project is about).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavloc.errors import ConfigError

__all__ = [
    "ByteTrackConfig",
    "BotSortConfig",
    "SingleTargetMetricConfig",
    "load_tracker_config",
    "DEFAULTS_DIR",
]

DEFAULTS_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class ByteTrackConfig:
    """ByteTrack: two-stage association (high-score detections, then low-score ones) with a lost buffer."""

    track_high_thresh: float = 0.25  # first association takes detections with score >= this
    track_low_thresh: float = 0.1  # second association takes track_low_thresh < score < track_high_thresh
    new_track_thresh: float = 0.25  # an unmatched high detection starts a track when score >= this
    track_buffer: int = 30  # frames (at 30 fps) a lost track is kept for re-identification
    match_thresh: float = 0.8  # max cost (1 - IoU, score-fused) in the first association
    second_match_thresh: float = 0.5  # max 1 - IoU in the low-score association
    unconfirmed_match_thresh: float = 0.7  # max cost for tentative (one-frame) tracks
    fuse_score: bool = True  # cost = 1 - IoU * score, as ByteTrack's MOT setting
    frame_rate: float = 30.0  # the lost buffer is track_buffer * frame_rate / 30 frames
    size_floor_px: float = 4.0  # Kalman noise uses max(size, this): tiny targets keep a usable gate
    std_weight_position: float = 1.0 / 20
    std_weight_velocity: float = 1.0 / 160
    kind: str = "bytetrack"

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class BotSortConfig(ByteTrackConfig):
    """BoT-SORT: ByteTrack association + XYWH Kalman state, camera-motion compensation, appearance cost."""

    gmc_method: str = "sparse_optflow"  # "sparse_optflow" (LK flow + RANSAC affine) or "none"
    gmc_downscale: int = 2  # frames are shrunk by this before feature tracking
    gmc_max_corners: int = 1000
    gmc_quality: float = 0.01
    gmc_min_distance: float = 1.0
    gmc_ransac_px: float = 3.0  # RANSAC reprojection threshold at the downscaled size
    with_reid: bool = False  # appearance cost (needs an encoder or per-detection embeddings)
    proximity_thresh: float = 0.5  # appearance is used only where 1 - IoU < this
    appearance_thresh: float = 0.25  # max cosine distance (halved, as BoT-SORT) to accept appearance
    feature_momentum: float = 0.9  # exponential smoothing of a track's appearance feature
    kind: str = "botsort"


@dataclass(frozen=True)
class SingleTargetMetricConfig:
    """Paper section 3.4: LTMR counts frames of trajectories longer than ``long_track_frames``."""

    long_track_frames: int = 30  # 1 s at 30 fps; the paper does not give its threshold


def _check(cfg: ByteTrackConfig) -> None:
    for name in ("track_high_thresh", "track_low_thresh", "new_track_thresh"):
        v = getattr(cfg, name)
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"tracker.{name}={v}: a score threshold must lie in [0, 1]")
    if cfg.track_low_thresh > cfg.track_high_thresh:
        raise ConfigError(
            f"tracker.track_low_thresh={cfg.track_low_thresh} > track_high_thresh={cfg.track_high_thresh}: "
            "the low band must sit below the high one"
        )
    for name in ("match_thresh", "second_match_thresh", "unconfirmed_match_thresh"):
        v = getattr(cfg, name)
        if not 0.0 < v <= 1.0:
            raise ConfigError(f"tracker.{name}={v}: a cost threshold must lie in (0, 1]")
    if cfg.track_buffer < 0 or cfg.frame_rate <= 0:
        raise ConfigError("tracker.track_buffer must be >= 0 and tracker.frame_rate > 0")
    if isinstance(cfg, BotSortConfig):
        if cfg.gmc_method not in ("sparse_optflow", "none"):
            raise ConfigError(f"tracker.gmc_method={cfg.gmc_method!r}: use 'sparse_optflow' or 'none'")
        if cfg.gmc_downscale < 1:
            raise ConfigError(f"tracker.gmc_downscale={cfg.gmc_downscale}: must be an integer >= 1")


_BY_KIND: dict[str, type[ByteTrackConfig]] = {"bytetrack": ByteTrackConfig, "botsort": BotSortConfig}


def load_tracker_config(source: str | Path | dict | None = "bytetrack", **overrides: Any) -> ByteTrackConfig:
    """Config from a name (``bytetrack``/``botsort``: the YAML shipped here), a YAML path, or a dict.

    ``overrides`` replace keys; an unknown key is a one-line :class:`ConfigError` naming it.
    """
    if source is None:
        source = "bytetrack"
    if isinstance(source, dict):
        data = dict(source)
        where = "tracker dict"
    else:
        path = Path(source)
        if str(source) in _BY_KIND and not (DEFAULTS_DIR / f"{source}.yaml").is_file():
            # A wheel without the YAML files: the dataclass defaults are the same values.
            return _BY_KIND[str(source)](**overrides)
        if not path.suffix and (DEFAULTS_DIR / f"{source}.yaml").is_file():
            path = DEFAULTS_DIR / f"{source}.yaml"
        if not path.is_file():
            raise ConfigError(
                f"tracker config {source!r}: no such file; use 'bytetrack', 'botsort' or a YAML path"
            )
        import yaml

        data = yaml.safe_load(path.read_text()) or {}
        where = str(path)
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping of tracker keys")
    data.update(overrides)
    kind = data.get("kind", "bytetrack")
    cls = _BY_KIND.get(kind)
    if cls is None:
        raise ConfigError(f"{where}: kind={kind!r}; use 'bytetrack' or 'botsort'")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown tracker key(s) {unknown}; known keys: {sorted(known)}")
    return cls(**data)
