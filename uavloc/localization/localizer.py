"""One frame of PiLoT localisation in the runtime: anchors from the reference render, JNGO from hypotheses.

Mirrors ``models.pilot.PiLoT.localize_pyramids`` in numpy (tests hold them to the same pose).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import PinholeCamera
from uavloc.localization.extractor import Pyramid
from uavloc.localization.jngo import JNGO, LevelMaps, sample_maps
from uavloc.localization.sampling import (
    gradient_magnitude,
    mean_reprojection_distance,
    prior_gate,
    recenter_pose,
    rotation_aware_hypotheses,
    sample_anchors,
    uncenter_pose,
)


def level_intrinsics(camera: PinholeCamera, stride: int) -> np.ndarray:
    """(fx, fy, cx, cy) of the 1/stride feature map under the pixel-centre convention."""
    s = 1.0 / stride
    return np.array([camera.fx * s, camera.fy * s, (camera.cx + 0.5) * s - 0.5, (camera.cy + 0.5) * s - 0.5])


@dataclass
class LocalizerConfig:
    """Every number of the per-frame solve; ``from_model`` starts from what the exporter recorded."""

    n_anchors: int = 500
    iterations: tuple[int, ...] = (2, 3, 4)
    robust: str = "huber"
    robust_scale: float = 0.2
    robust_alpha: float = 0.0
    damping: tuple[float, ...] = (1e-3,) * 6
    keep_top_k: int = 4
    min_valid_fraction: float = 0.1
    use_confidence: bool = True
    texture_weighted_anchors: bool = True
    # Hypotheses while tracking (around the motion prediction) ...
    yaw_offsets_deg: tuple[float, ...] = (0, -3, 3, -6, 6, -9, 9)
    pitch_offsets_deg: tuple[float, ...] = (0, -3, 3)
    translation_offsets_m: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    # ... and after a rejection or at a cold start: a wider yaw x translation grid.
    cold_yaw_offsets_deg: tuple[float, ...] = (0, -4, 4, -8, 8, -12, 12)
    cold_pitch_offsets_deg: tuple[float, ...] = (0, -4, 4)
    cold_translation_m: float = 10.0
    # Acceptance: at least this fraction of anchors projecting into the query, and a final cost (mean
    # robust cost of unit-feature residuals) at most max_cost, or at most agreed_max_cost when at
    # least min_agreement of the keep_top_k hypotheses ended on the answer (their anchors within
    # agreement_px, mean, of its projection). A basin that several starts reach is rarely a wrong
    # one, so it may cost more: right night frames do. `uavloc calibrate-cost` chooses all three.
    max_cost: float = 0.42
    min_accept_fraction: float = 0.5
    agreed_max_cost: float = 0.0  # <= max_cost: off
    min_agreement: int = 2
    agreement_px: float = 1.0
    seed: int = 0

    @classmethod
    def from_model(cls, preprocessing: dict[str, Any], **overrides: Any) -> LocalizerConfig:
        known = {f.name for f in fields(cls)}
        bad = sorted(set(overrides) - known)
        if bad:
            raise InputError(f"unknown localizer setting(s) {bad}; known: {sorted(known)}")
        values: dict[str, Any] = {}
        mapping = {"lm_iterations": "iterations"}
        for key, value in preprocessing.items():
            name = mapping.get(key, key)
            if name in known:
                values[name] = value
        values.update(overrides)
        for name in ("iterations", "damping", "yaw_offsets_deg", "pitch_offsets_deg"):
            if name in values:
                values[name] = tuple(float(v) if name != "iterations" else int(v) for v in values[name])
        if "translation_offsets_m" in values:
            values["translation_offsets_m"] = tuple(
                tuple(float(x) for x in t) for t in values["translation_offsets_m"]
            )
        return cls(**values)

    def hypotheses(self, T_prior: np.ndarray, wide: bool) -> np.ndarray:
        if not wide:
            return rotation_aware_hypotheses(
                T_prior, self.yaw_offsets_deg, self.pitch_offsets_deg, self.translation_offsets_m
            )
        d = self.cold_translation_m
        shifts = [(0.0, 0.0, 0.0)] + ([(d, 0, 0), (-d, 0, 0), (0, d, 0), (0, -d, 0)] if d > 0 else [])
        return rotation_aware_hypotheses(
            T_prior, self.cold_yaw_offsets_deg, self.cold_pitch_offsets_deg, shifts
        )


@dataclass
class FrameEstimate:
    """The localiser's answer for one frame (``T_cw`` in the map's ENU frame)."""

    T_cw: np.ndarray
    cost: float
    valid_fraction: float
    accepted: bool
    reason: str = ""
    n_anchors: int = 0
    n_hypotheses: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    prior_cost: float = float("nan")  # the same cost at the prior, before any step
    # kept hypotheses that ended on the answer (itself included; LocalizerConfig.agreement_px)
    agreement: int = 0


@dataclass
class PreparedReference:
    """What a reference render contributes to every solve against it (``anchors`` None: no depth)."""

    T_ref: np.ndarray
    origin: np.ndarray | None  # anchors are stored relative to their mean, for conditioning
    anchors: np.ndarray | None  # [M,3] float32
    levels: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # per level: features [M,C], confidence [M], k


class FrameLocalizer:
    """Align a query feature pyramid to a reference render's pyramid, starting around ``T_prior``."""

    def __init__(self, config: LocalizerConfig, strides: Sequence[int] = (4, 2, 1)):
        self.config = config
        self.strides = tuple(int(s) for s in strides)
        self.lm = JNGO(
            iterations=config.iterations,
            robust=config.robust,
            robust_scale=config.robust_scale,
            robust_alpha=config.robust_alpha,
            damping=config.damping,
            keep_top_k=config.keep_top_k,
            min_valid_fraction=config.min_valid_fraction,
            use_confidence=config.use_confidence,
        )
        self.rng = np.random.default_rng(config.seed)

    def prepare(
        self,
        reference: Pyramid,
        ref_image: np.ndarray,
        ref_depth: np.ndarray,
        camera: PinholeCamera,
        T_ref: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> PreparedReference:
        """Anchors with depth and the reference features at them: once per reference render.

        Separate from :meth:`solve` so the render thread does it, and a reference reused for several
        queries (``FlightConfig.reference_every``) is prepared only once. ``rng`` draws the anchors.
        """
        cfg = self.config
        if len(reference) != len(self.strides):
            raise InputError(f"pyramids need {len(self.strides)} levels, got {len(reference)}")
        weights = gradient_magnitude(ref_image) if cfg.texture_weighted_anchors else None
        anchors_w, _ = sample_anchors(ref_depth, camera.K, T_ref, cfg.n_anchors, rng or self.rng, weights)
        if len(anchors_w) == 0:
            return PreparedReference(T_ref, None, None, [])
        origin = anchors_w.mean(0)
        anchors = anchors_w - origin
        T_ref_c = recenter_pose(T_ref, origin)
        points_ref = anchors @ T_ref_c[:3, :3].T + T_ref_c[:3, 3]
        inv_z = 1.0 / np.maximum(points_ref[:, 2], 1e-6)
        levels = []
        for (fr, cr), stride in zip(reference, self.strides):
            k = level_intrinsics(camera, stride)
            uv = np.stack(
                [k[0] * points_ref[:, 0] * inv_z + k[2], k[1] * points_ref[:, 1] * inv_z + k[3]], -1
            )
            maps = np.concatenate([fr, cr[..., None]], -1)
            ref, _ = sample_maps(maps, uv.astype(np.float32))
            levels.append((np.ascontiguousarray(ref[:, :-1]), np.ascontiguousarray(ref[:, -1]), k))
        return PreparedReference(T_ref, origin, anchors.astype(np.float32), levels)

    def solve(
        self,
        query: Pyramid,
        prepared: PreparedReference,
        T_prior: np.ndarray,
        wide: bool = False,
        gate: tuple[float, float] | None = None,
    ) -> FrameEstimate:
        """Pose of the query against a prepared reference, starting around ``T_prior``.

        ``gate = (metres, degrees)``: only a pose whose camera centre and rotation are this close to
        ``T_prior`` may be the answer (the prior's error bound); none within it is a rejection.
        """
        cfg = self.config
        if len(query) != len(self.strides):
            raise InputError(f"pyramids need {len(self.strides)} levels, got {len(query)}")
        if prepared.anchors is None:
            return FrameEstimate(
                T_prior, float("inf"), 0.0, False, "reference render has no depth (off the map?)"
            )
        origin = prepared.origin
        T_init = recenter_pose(cfg.hypotheses(T_prior, wide), origin)
        levels = [
            LevelMaps(fq, cq, f_ref, c_ref, k) for (fq, cq), (f_ref, c_ref, k) in zip(query, prepared.levels)
        ]
        admissible = None if gate is None else prior_gate(recenter_pose(T_prior, origin), *gate)
        result = self.lm.run(levels, prepared.anchors, T_init, admissible)
        T_cw = uncenter_pose(result.T_cw, origin)
        reason = ""
        if not result.admissible:
            reason = f"no solution within {gate[0]:g} m / {gate[1]:g} deg of the prior pose"
        elif not np.isfinite(result.cost):
            reason = "too few anchors project into the query"
        elif result.valid_fraction < cfg.min_accept_fraction:
            reason = f"only {result.valid_fraction:.0%} of anchors inside the query"
        k_fine = prepared.levels[-1][2]
        shift_px = mean_reprojection_distance(result.T_cw, result.hypotheses, prepared.anchors, k_fine)
        agreement = int((shift_px <= cfg.agreement_px).sum())
        agreed = agreement >= cfg.min_agreement and result.cost <= cfg.agreed_max_cost
        if not reason and result.cost > cfg.max_cost and not agreed:
            reason = f"cost {result.cost:.3f} > max_cost {cfg.max_cost:g}"
            if cfg.agreed_max_cost > cfg.max_cost:
                reason += (
                    f" ({agreement} of {len(result.hypotheses)} hypotheses agree; {cfg.min_agreement} "
                    f"allow up to {cfg.agreed_max_cost:g})"
                )
        if not np.all(np.isfinite(T_cw)):
            T_cw, reason = T_prior, "non-finite pose from the optimiser"
        prior_cost = self.lm.cost(levels[-1], prepared.anchors, recenter_pose(T_prior, origin)[None])[0]
        return FrameEstimate(
            T_cw, result.cost, result.valid_fraction, not reason, reason, len(prepared.anchors), len(T_init),
            prior_cost=float(prior_cost[0]), agreement=agreement,
        )  # fmt: skip

    def localize(
        self,
        query: Pyramid,
        reference: Pyramid,
        ref_image: np.ndarray,
        ref_depth: np.ndarray,
        camera: PinholeCamera,
        T_ref: np.ndarray,
        T_prior: np.ndarray,
        wide: bool = False,
    ) -> FrameEstimate:
        """Pose of the query; ``wide`` searches the cold-start grid (after a loss or at the first frame)."""
        return self.solve(query, self.prepare(reference, ref_image, ref_depth, camera, T_ref), T_prior, wide)
