"""The navigation loop (papers/002 Fig. 3.1): IMU prediction at 200 Hz, and per frame (30 Hz)
local map at the predicted pose -> matching -> PnP (>= 4 matches) or centroid update -> EKF.

:class:`Navigator` is the online object (feed IMU samples and frames in arrival order);
:func:`run_navigation` drives it over recorded data and returns the trajectory and one diagnostics
row per frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from uavloc.errors import InputError
from uavloc.geometry import PinholeCamera, invert, matrix_to_quat, transform_points
from uavloc.imu.euroc import ImuData

from .config import NavigationConfig
from .descriptor_reuse import ReusingDescriber
from .eskf import POSITION_VELOCITY, ErrorStateEKF
from .fusion import DelayedFusion, LandmarkMeasurement, PoseMeasurement
from .maps import FrameSegments, LocalMap, SegmentMap, descriptor_rotation, local_map
from .matching import MatchConfig, Matches, SegmentMatcher
from .pnp import body_pose_covariance, solve_segment_pnp
from .structure import StructureLayer

__all__ = ["Navigator", "NavigationResult", "run_navigation"]

DIAG_FIELDS = (
    "t", "n_segments", "n_candidates", "n_matches", "n_low_overlap", "n_correct", "kind", "pnp_inliers", "pnp_rms_px",
    "accepted", "mahalanobis2", "gate", "p_pred_x", "p_pred_y", "p_pred_z", "p_meas_x", "p_meas_y", "p_meas_z",
    "latency_s", "structure_points", "structure_overlap", "structure_min_info",
)  # fmt: skip


class Navigator:
    """Online segment-based navigation against one global map."""

    def __init__(
        self,
        global_map: SegmentMap,
        camera: PinholeCamera,
        T_bc: np.ndarray,
        config: NavigationConfig | None = None,
        describe: Callable[[list[np.ndarray]], np.ndarray] | None = None,
    ):
        self.map = global_map
        self.camera = camera
        self.T_bc = np.asarray(T_bc, dtype=np.float64)
        config = NavigationConfig() if config is None else config
        self.config = config
        built = global_map.meta.get("descriptor_frame")
        if built is not None and built != config.descriptor_frame:
            raise InputError(
                f"the map's descriptors were computed in the {built} frame but descriptor_frame is "
                f"{config.descriptor_frame!r}; set descriptor_frame={built} or rebuild the map"
            )
        self.describe = describe
        self._describe_frame = (
            ReusingDescriber(describe, camera.K, config.descriptor_reuse) if describe is not None else None
        )
        self.ekf = ErrorStateEKF(
            config.noise, np.array([0.0, 0.0, -config.gravity_m_s2]), config.gate_probability
        )
        self.fusion = DelayedFusion(self.ekf, config.buffer_s)
        # structure classes are fitted as one surface (structure.py), the other segments matched
        self.structure_labels = np.asarray(config.structure_ids(global_map.meta.get("class_names")), np.int64)
        structure = np.isin(global_map.labels, self.structure_labels)
        self.structure = (
            StructureLayer(global_map, tuple(self.structure_labels), config.structure_voxel_m,
                           config.structure_normal_k, config.structure_max_curvature)
            if structure.any() else None
        )  # fmt: skip
        if self.structure is None:  # no structure in the map: its classes are matched like the rest
            self.structure_labels = self.structure_labels[:0]
        self.matcher = SegmentMatcher(global_map, config.match, rows=~structure)
        # one KD-tree over every map point, with the segment of each point, for the centroid fit
        self._tree = cKDTree(global_map.points) if len(global_map.points) else None
        self._point_segment = np.repeat(np.arange(len(global_map)), np.diff(global_map.offsets))

    def initialize(self, t: float, p: np.ndarray, v: np.ndarray, q: np.ndarray) -> None:
        c = self.config.init
        self.ekf.initialize(
            t, p, v, q, c.sigma_p_m, c.sigma_v_m_s, np.radians(c.sigma_theta_deg), c.sigma_ba_m_s2,
            np.radians(c.sigma_bg_deg_s),
        )  # fmt: skip

    def add_imu(self, t: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        self.fusion.add_imu(t, gyro, accel)

    def current_descriptor_rotation(self) -> np.ndarray | None:
        """Rotation for describing a frame captured now (``maps.descriptor_rotation`` with the filter's
        latest attitude), for a front end that describes in its own thread. That attitude is the
        newest IMU sample's, up to the front end's latency after the capture: the grid's alignment
        removes the yaw that moved meanwhile, and roll and pitch barely move in that time."""
        state = self.ekf.state
        R_wc = None if state is None else state.R @ self.T_bc[:3, :3]
        return descriptor_rotation(self.config.descriptor_frame, R_wc)

    def add_frame(self, frame: FrameSegments) -> dict:
        """Localise one frame (captured at ``frame.t``) and update the EKF; returns its diagnostics."""
        cfg = self.config
        pred = self.fusion.state_at(frame.t)
        T_wc_pred = pred.T_wb @ self.T_bc
        row = dict.fromkeys(DIAG_FIELDS, float("nan"))
        row.update(t=frame.t, n_segments=len(frame), n_candidates=0, n_matches=0, n_low_overlap=0, n_correct=0, kind="none",
                   pnp_inliers=0, accepted=False)  # fmt: skip
        row.update(p_pred_x=pred.p[0], p_pred_y=pred.p[1], p_pred_z=pred.p[2])
        if len(frame) == 0:
            return row
        structure = None
        if self.structure is not None:
            is_structure = np.isin(frame.labels, self.structure_labels)
            if is_structure.any():
                structure = self.structure_point(frame, is_structure, T_wc_pred, row)
                frame = frame.subset(~is_structure)
        if len(frame) == 0 and frame.descriptors is None:  # structure only: nothing to describe
            frame.descriptors = np.zeros((0, self.map.descriptor_dim), np.float32)
        if frame.descriptors is None:
            if self.describe is None:
                raise InputError("frame segments carry no descriptors and no descriptor model was given")
            frame.descriptors = self._describe_frame(
                frame, descriptor_rotation(cfg.descriptor_frame, T_wc_pred[:3, :3])
            )
        local = local_map(frame, T_wc_pred)
        sigma_pos = float(np.sqrt(np.trace(pred.P[0:3, 0:3])))
        gate_m = max(cfg.match.max_centroid_m, cfg.max_centroid_sigma * sigma_pos)
        if gate_m != self.matcher.config.max_centroid_m:
            self.matcher.config = MatchConfig(**{**cfg.match.__dict__, "max_centroid_m": gate_m})
        m = self.matcher.match(local)
        points_w, seen_c, overlap = self.measured_points(local, m)
        shaped = overlap >= cfg.min_overlap
        m, points_w, seen_c = m.subset(shaped), points_w[shaped], seen_c[shaped]
        row.update(n_candidates=m.n_candidates, n_matches=len(m), n_low_overlap=int((~shaped).sum()))
        known = frame.instance_ids[m.local] >= 0
        if known.any():
            row["n_correct"] = int(np.sum(frame.instance_ids[m.local] == self.map.ids[m.map]))
        if len(m) == 1 and sigma_pos > cfg.lone_match_max_sigma_m:
            m, points_w, seen_c = m.subset([]), points_w[:0], seen_c[:0]
        if len(m) == 0 and structure is None:
            return row
        measurement = None
        if cfg.use_pnp and len(m) >= cfg.pnp.min_matches:
            if cfg.pnp_image_point == "mask_centre":
                uv = frame.centres_px[m.local]
            else:
                uv = self.camera.project(seen_c)[0]
            # the matched 3D points carry ~landmark_sigma_m of error: its size in the image at their depth
            z = float(np.median(local.centroids_c[m.local, 2]))
            sigma_px = max(cfg.pnp.sigma_px, self.camera.fx * cfg.landmark_sigma_m / max(z, 0.1))
            sol = solve_segment_pnp(
                points_w, uv, self.camera.K, cfg.pnp, np.asarray(self.camera.dist), sigma_px
            )
            row.update(pnp_inliers=int(sol.inliers.sum()), pnp_rms_px=sol.rms_px)
            if sol.T_cw is not None:
                p, R, cov = body_pose_covariance(sol.cov_delta, sol.T_cw, self.T_bc)
                floor = np.r_[
                    np.full(3, cfg.pose_sigma_floor_m**2),
                    np.full(3, np.radians(cfg.pose_sigma_floor_deg) ** 2),
                ]
                cov = cov + np.diag(floor)
                measurement = PoseMeasurement(frame.t, p, R, cov)
                row.update(kind="pose", p_meas_x=p[0], p_meas_y=p[1], p_meas_z=p[2])
        # Optionally few centroids correct position and velocity only: one or two segments cannot tell
        # a tilt or a bias from their own centroid error (docs/navigation.md, "Lone matches").
        n_points = len(m) + (structure is not None)
        states = POSITION_VELOCITY if n_points < cfg.full_state_min_matches else None
        if len(m) == 0 and not cfg.structure_alone_corrects_attitude:
            states = POSITION_VELOCITY
        tag = "+structure" if structure is not None else ""

        def landmarks(with_objects: bool) -> LandmarkMeasurement:
            """The matched centroids (``with_objects``; recorded in the row) and the structure point,
            each with its covariance."""
            pts, seen = (points_w, seen_c) if with_objects else (points_w[:0], seen_c[:0])
            cov = np.repeat(np.eye(3)[None] * cfg.landmark_sigma_m**2, len(pts), axis=0)
            if structure is not None:
                pts, seen = np.vstack([pts, structure[0]]), np.vstack([seen, structure[1]])
                cov = np.concatenate([cov, structure[2][None]])
            lever_b = seen @ self.T_bc[:3, :3].T + self.T_bc[:3, 3]
            if with_objects:
                p = np.mean(pts - lever_b @ pred.R.T, axis=0)
                row.update(p_meas_x=p[0], p_meas_y=p[1], p_meas_z=p[2])
            return LandmarkMeasurement(frame.t, pts, lever_b, cov, states)

        if measurement is None:  # fewer than 4 matches, or PnP failed: centroid (position) update
            measurement = landmarks(True)
            row["kind"] = ("landmarks" + tag) if len(m) else "structure"
        result = self.fusion.add_measurement(measurement)
        if result is not None and not result.accepted and row["kind"] == "pose":
            # PnP pose gated out (e.g. a wrong match among few): fall back to the per-point-gated centroids
            fallback = landmarks(True)
            result = self.fusion.add_measurement(fallback)
            if result is not None:
                measurement = fallback
                row["kind"] = "pose->landmarks" + tag
        elif result is not None and row["kind"] == "pose" and structure is not None:
            self.fusion.add_measurement(landmarks(False))  # the structure beside the PnP pose
            row["kind"] = "pose" + tag
        if result is not None:
            row.update(accepted=bool(result.accepted), mahalanobis2=result.mahalanobis2, gate=result.gate)
        row["_measurement"] = measurement
        return row

    def structure_point(
        self, frame: FrameSegments, is_structure: np.ndarray, T_wc_pred: np.ndarray, row: dict
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The points of the frame's ``is_structure`` segments fitted to the map's structure: (world
        point, the same point in the camera frame, its 3x3 covariance), or None when too few land."""
        cfg = self.config
        idx = np.flatnonzero(np.repeat(is_structure, np.diff(frame.offsets)))  # no copy of the walls
        idx = idx[frame.points[idx, 2] <= cfg.structure_max_range_m]
        if len(idx) == 0:
            return None
        pts_c = frame.points[idx[:: max(1, len(idx) // cfg.structure_max_points)]]
        pts_w = transform_points(T_wc_pred, pts_c)
        sigma_depth = cfg.structure_depth_noise_per_m2 * pts_c[:, 2] ** 2
        weights = 1.0 / (sigma_depth**2 + cfg.structure_voxel_m**2)
        fit = self.structure.align(pts_w, cfg.refine_iterations, cfg.refine_max_nn_m, weights=weights,
                                   probe_iterations=cfg.structure_probe_iterations)  # fmt: skip
        if fit is None:
            return None
        info = float(3.0 * np.linalg.eigvalsh(fit.information)[0])
        row.update(structure_points=fit.n_points, structure_overlap=fit.overlap, structure_min_info=info)
        if fit.overlap < cfg.structure_min_overlap or fit.n_points < cfg.refine_min_points:
            return None
        seen_c = weights @ pts_c / weights.sum()  # the point the weighted fit moved
        point_w = transform_points(T_wc_pred, seen_c) + fit.offset
        return point_w, seen_c, fit.covariance(cfg.structure_sigma_m, cfg.structure_min_information)

    def measured_points(self, local: LocalMap, m: Matches) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per match: the world point, the same point in the camera frame, and the shape overlap.

        "none" (the thesis): the map centroid and the local segment's centroid. "nn": a
        translation-only nearest-neighbour fit of each local segment to its map segment's points
        (from the predicted placement; all segments in one KD-tree query); the point is then the
        centroid of the local points that landed on the map segment (so the part of a mask that spilt
        onto the background does not drag it) at its fitted world position. Overlap: the fraction of
        the local points within ``refine_max_nn_m`` of a point of the matched map segment, at the
        fitted placement ("nn") or with the two centroids superposed ("none").
        """
        cfg = self.config
        out = self.map.centroids[m.map].copy()
        seen_c = local.centroids_c[m.local].copy()
        if len(m) == 0 or self._tree is None:
            return out, seen_c, np.ones(len(m))
        segs = [local.frame.segment(int(i)) for i in m.local]
        segs = [s[:: max(1, len(s) // cfg.refine_max_points)] for s in segs]
        group = np.repeat(np.arange(len(segs)), [len(s) for s in segs])
        pts_c = np.concatenate(segs)
        pts = transform_points(local.T_wc, pts_c)
        target = m.map[group]
        if cfg.centroid_refinement == "none":
            off = out - local.centroids_w[m.local]
            on, _ = self._on_target(pts + off[group], target, cfg.refine_max_nn_m)
            return out, seen_c, _group_fraction(on, group, len(segs))
        off = np.zeros((len(segs), 3))
        fitted = np.zeros(len(segs), dtype=bool)
        for it in range(cfg.refine_iterations):
            moved = pts + off[group]
            ok, nn = self._on_target(moved, target, cfg.refine_max_nn_m * (4.0 if it == 0 else 1.0))
            counts = np.bincount(group[ok], minlength=len(segs))
            good = counts >= cfg.refine_min_points
            if not good.any():
                break
            diff = self._tree.data[nn[ok]] - moved[ok]
            off[good] += _group_median(diff, group[ok], counts)[good]
            fitted |= good
        on, _ = self._on_target(pts + off[group], target, cfg.refine_max_nn_m)
        overlap = _group_fraction(on, group, len(segs))
        n_on = np.bincount(group[on], minlength=len(segs))
        use = fitted & (n_on > 0)
        if use.any():
            mean_c = np.stack([np.bincount(group[on], pts_c[on, a], len(segs)) for a in range(3)], 1)
            seen_c[use] = mean_c[use] / n_on[use, None]
            out[use] = seen_c[use] @ local.T_wc[:3, :3].T + local.T_wc[:3, 3] + off[use]
        return out, seen_c, overlap

    def _on_target(self, pts: np.ndarray, target: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray]:
        """Whether each point's nearest map point (within ``bound``) is on its ``target`` segment, and
        that nearest point's index (meaningful where the flag is set)."""
        d, nn = self._tree.query(pts, distance_upper_bound=bound)
        on = np.isfinite(d)
        on[on] &= self._point_segment[nn[on]] == target[on]
        return on, nn


def _group_fraction(flags: np.ndarray, group: np.ndarray, n: int) -> np.ndarray:
    """Per group, the fraction of its entries whose flag is set."""
    return np.bincount(group[flags], minlength=n) / np.maximum(np.bincount(group, minlength=n), 1)


def _group_median(values: np.ndarray, group: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-group median [G, 3] of ``values`` [n, 3] (robust to the non-overlapping edge points)."""
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    lo = starts + np.maximum(counts - 1, 0) // 2
    hi = starts + np.maximum(counts, 1) // 2
    hi = np.where(counts > 0, np.minimum(hi, starts + counts - 1), lo)
    out = np.zeros((len(counts), 3))
    if len(values) == 0:
        return out
    for a in range(3):
        v = values[np.lexsort((values[:, a], group)), a]
        valid = counts > 0
        out[valid, a] = 0.5 * (v[lo[valid]] + v[hi[valid]])
    return out


@dataclass
class NavigationResult:
    """Online estimate at every IMU sample and one diagnostics row per frame."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    sigma_p: np.ndarray
    diagnostics: list[dict] = field(default_factory=list)
    stats: dict = field(default_factory=dict)

    def finalise_diagnostics(self) -> None:
        """Replace each row's result by the measurement's final one (a later replay may re-decide it)."""
        for row in self.diagnostics:
            m = row.pop("_measurement", None)
            if m is not None and m.result is not None:
                row.update(
                    accepted=bool(m.result.accepted), mahalanobis2=m.result.mahalanobis2, gate=m.result.gate
                )


def run_navigation(
    navigator: Navigator, imu: ImuData, t_imu: np.ndarray, frames: list[FrameSegments]
) -> NavigationResult:
    """Drive ``navigator`` (initialised) over body-frame ``imu`` and ``frames`` in arrival order
    (frame arrival = capture + ``config.frame_latency_s``)."""
    if navigator.ekf.state is None:
        raise InputError("initialise the navigator (initial pose) before running it")
    latency = navigator.config.frame_latency_s
    order = sorted(range(len(frames)), key=lambda i: frames[i].t)
    arrivals = [frames[i].t + latency for i in order]
    n = len(t_imu)
    p, v, ba, bg, sp = (np.empty((n, k)) for k in (3, 3, 3, 3, 3))
    Rs = np.empty((n, 3, 3))
    rows: list[dict] = []
    j = 0
    import time

    start = time.perf_counter()
    frame_time = 0.0
    for i in range(n):
        while i > 0 and j < len(order) and arrivals[j] <= t_imu[i]:
            if frames[order[j]].t >= navigator.fusion.oldest_time:  # older: before the run started
                f0 = time.perf_counter()
                rows.append(navigator.add_frame(frames[order[j]]))
                rows[-1]["latency_s"] = latency
                frame_time += time.perf_counter() - f0
            j += 1
        navigator.add_imu(float(t_imu[i]), imu.gyro[i], imu.accel[i])
        s = navigator.ekf.state
        p[i], v[i], Rs[i], ba[i], bg[i] = s.p, s.v, s.R, s.ba, s.bg
        sp[i] = np.sqrt(np.diag(s.P)[0:3])
    total = time.perf_counter() - start
    res = NavigationResult(t_imu, p, v, matrix_to_quat(Rs), ba, bg, sp, rows)
    res.finalise_diagnostics()
    res.stats = {
        "wall_s": total, "frame_s": frame_time, "imu_samples": n, "frames": len(rows),
        "realtime_factor": float((t_imu[-1] - t_imu[0]) / total) if n > 1 and total > 0 else float("nan"),
        "spd_repairs": navigator.ekf.spd_repairs, "replays": navigator.fusion.replays,
        "dropped_late": navigator.fusion.dropped_late,
    }  # fmt: skip
    return res


def camera_centre(T_wb: np.ndarray, T_bc: np.ndarray) -> np.ndarray:
    return (T_wb @ T_bc)[:3, 3]


def T_cw_of(T_wb: np.ndarray, T_bc: np.ndarray) -> np.ndarray:
    return invert(T_wb @ T_bc)
