"""BoT-SORT (Aharon et al., 2022): ByteTrack association with a width/height Kalman state, camera-motion
compensation, and an optional appearance cost.

Differences from :class:`ByteTracker`:

* the Kalman state is ``(cx, cy, w, h)`` + velocities (:class:`KalmanFilterXYWH`);
* before association every track is warped by the frame-to-frame affine of :class:`SparseFlowGMC`
  (needs the frame; without one the tracker runs with identity motion);
* with ``with_reid``, the first-stage cost is ``min(IoU cost, appearance cost)`` where the appearance
  cost (half the cosine distance) counts only for pairs that overlap (IoU cost < ``proximity_thresh``)
  and look alike (< ``appearance_thresh``). Features come from ``features=`` or from ``encoder(image,
  boxes) -> (N, D)`` (e.g. :class:`uavloc.tracking.appearance.HistogramEncoder`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavloc.tracking.bytetrack import ByteTracker
from uavloc.tracking.config import BotSortConfig
from uavloc.tracking.gmc import SparseFlowGMC, apply_affine_to_states
from uavloc.tracking.kalman import KalmanFilterXYWH, xywh_to_xyxy, xyxy_to_xywh
from uavloc.tracking.matching import embedding_distance, fuse_score, iou_distance
from uavloc.tracking.tracks import Track, TrackerOutput

__all__ = ["BotSortTracker"]


class BotSortTracker(ByteTracker):
    """BoT-SORT; ``encoder`` (optional) maps ``(image, boxes)`` to appearance features."""

    _size_velocity = [6, 7]  # vw, vh

    def __init__(
        self,
        config: BotSortConfig | None = None,
        encoder: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ):
        cfg = config or BotSortConfig()
        super().__init__(cfg)
        self.encoder = encoder
        self.gmc = (
            SparseFlowGMC(
                cfg.gmc_downscale,
                cfg.gmc_max_corners,
                cfg.gmc_quality,
                cfg.gmc_min_distance,
                cfg.gmc_ransac_px,
            )
            if cfg.gmc_method == "sparse_optflow"
            else None
        )
        self.last_affine = np.eye(2, 3)

    def reset(self) -> None:
        self.__init__(self.cfg, self.encoder)

    def _make_filter(self):
        c = self.cfg
        return KalmanFilterXYWH(c.std_weight_position, c.std_weight_velocity, size_floor_px=c.size_floor_px)

    @staticmethod
    def _to_measure(boxes: np.ndarray) -> np.ndarray:
        return xyxy_to_xywh(boxes)

    @staticmethod
    def _to_boxes(means: np.ndarray) -> np.ndarray:
        return xywh_to_xyxy(means[:, :4])

    def update(self, boxes, scores, classes=None, image=None, features=None) -> TrackerOutput:
        if features is None and self.cfg.with_reid and self.encoder is not None and image is not None:
            b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
            features = self.encoder(image, b) if len(b) else np.zeros((0, 1))
        return super().update(boxes, scores, classes, image=image, features=features)

    def _compensate(self, tracks: list[Track], image: np.ndarray | None) -> None:
        if self.gmc is None or image is None:
            self.last_affine = np.eye(2, 3)
            return
        H = self.gmc.apply(image)
        self.last_affine = H
        if not tracks or np.allclose(H, np.eye(2, 3)):
            return
        mean, cov = apply_affine_to_states(
            np.stack([t.mean for t in tracks]), np.stack([t.cov for t in tracks]), H
        )
        for t, m, p in zip(tracks, mean, cov):
            t.mean, t.cov = m, p

    def _first_cost(self, tracks, boxes, scores, feats) -> np.ndarray:
        c = self.cfg
        iou_cost = iou_distance(self._boxes_of(tracks), boxes)
        far = iou_cost > c.proximity_thresh
        cost = fuse_score(iou_cost, scores) if c.fuse_score else iou_cost
        if c.with_reid and feats is not None and len(tracks) and len(boxes):
            tf = np.stack([t.feature if t.feature is not None else np.zeros(feats.shape[1]) for t in tracks])
            emb = embedding_distance(tf, feats) / 2.0
            no_feat = np.array([t.feature is None for t in tracks])
            emb[emb > c.appearance_thresh] = 1.0
            emb[far] = 1.0
            emb[no_feat] = 1.0
            cost = np.minimum(cost, emb)
        return cost
