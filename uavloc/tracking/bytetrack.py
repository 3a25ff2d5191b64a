"""ByteTrack (Zhang et al., ECCV 2022): associate every detection box, high scores first.

Per frame: (1) predict all tracked and lost tracks; (2) match them to high-score detections by
score-fused ``1 - IoU``; (3) match the tracked ones left over to low-score detections by ``1 - IoU``
(recovers occluded / blurred tiny targets instead of discarding their weak boxes); (4) tentative
tracks of the last frame against the remaining high detections; (5) new tracks from unmatched
confident detections; (6) lost tracks older than the buffer are removed. IDs come from one counter
per tracker and are consumed by tentative tracks too, so they are not consecutive (as the paper notes).
"""

from __future__ import annotations

import numpy as np

from uavloc.errors import InputError
from uavloc.tracking.config import ByteTrackConfig
from uavloc.tracking.kalman import KalmanFilterXYAH, xyah_to_xyxy, xyxy_to_xyah
from uavloc.tracking.matching import fuse_score, iou_distance, linear_assignment
from uavloc.tracking.tracks import Track, TrackerOutput, TrackState

__all__ = ["ByteTracker"]


class ByteTracker:
    """ByteTrack on ``x1 y1 x2 y2`` boxes; :meth:`update` once per frame, in order."""

    _size_velocity = [7]  # state entries zeroed for tracks not seen last frame (vh for XYAH)

    def __init__(self, config: ByteTrackConfig | None = None):
        self.cfg = config or ByteTrackConfig()
        self.kf = self._make_filter()
        self.tracked: list[Track] = []
        self.lost: list[Track] = []
        self.frame_id = 0
        self._next_id = 0
        self.max_time_lost = int(round(self.cfg.frame_rate / 30.0 * self.cfg.track_buffer))

    # ----------------------------------------------------------------- filter layout hooks
    def _make_filter(self):
        c = self.cfg
        return KalmanFilterXYAH(c.std_weight_position, c.std_weight_velocity, size_floor_px=c.size_floor_px)

    @staticmethod
    def _to_measure(boxes: np.ndarray) -> np.ndarray:
        return xyxy_to_xyah(boxes)

    @staticmethod
    def _to_boxes(means: np.ndarray) -> np.ndarray:
        return xyah_to_xyxy(means[:, :4])

    # BoT-SORT overrides these two.
    def _compensate(self, tracks: list[Track], image: np.ndarray | None) -> None:
        pass

    def _first_cost(self, tracks: list[Track], boxes: np.ndarray, scores: np.ndarray, feats) -> np.ndarray:
        cost = iou_distance(self._boxes_of(tracks), boxes)
        return fuse_score(cost, scores) if self.cfg.fuse_score else cost

    # ----------------------------------------------------------------- public API
    def reset(self) -> None:
        """Forget every track and restart the id counter."""
        self.__init__(self.cfg)

    def update(
        self,
        boxes: np.ndarray,
        scores: np.ndarray,
        classes: np.ndarray | None = None,
        image: np.ndarray | None = None,
        features: np.ndarray | None = None,
    ) -> TrackerOutput:
        """Advance one frame with its detections; returns the confirmed tracks matched in this frame.

        ``image`` is used by camera-motion compensation (BoT-SORT), ``features`` (N, D) by the
        appearance cost; ByteTrack ignores both.
        """
        boxes, scores, classes = _check_detections(boxes, scores, classes)
        c = self.cfg
        self.frame_id += 1
        activated, refound, lost, removed = [], [], [], []

        high = scores >= c.track_high_thresh
        low = (scores > c.track_low_thresh) & ~high
        hi_idx, lo_idx = np.flatnonzero(high), np.flatnonzero(low)
        feats = None if features is None else np.asarray(features, dtype=np.float64)

        unconfirmed = [t for t in self.tracked if not t.is_activated]
        confirmed = [t for t in self.tracked if t.is_activated]
        pool = _joint(confirmed, self.lost)
        self._predict(pool)
        self._compensate(pool + unconfirmed, image)

        # 1) high-score detections against every tracked and lost track
        cost = self._first_cost(pool, boxes[hi_idx], scores[hi_idx], None if feats is None else feats[hi_idx])
        matches, u_track, u_det = linear_assignment(cost, c.match_thresh)
        self._apply(pool, matches, hi_idx, boxes, scores, classes, feats, activated, refound)
        hi_left = hi_idx[u_det]

        # 2) low-score detections against the still-unmatched *tracked* tracks (plain IoU)
        remain = [pool[i] for i in u_track if pool[i].state == TrackState.TRACKED]
        cost = iou_distance(self._boxes_of(remain), boxes[lo_idx])
        matches, u_track2, _ = linear_assignment(cost, c.second_match_thresh)
        self._apply(remain, matches, lo_idx, boxes, scores, classes, None, activated, refound)
        for i in u_track2:
            t = remain[i]
            if t.state != TrackState.LOST:
                t.state = TrackState.LOST
                lost.append(t)

        # 3) tentative tracks (one frame old) against the remaining high detections
        cost = iou_distance(self._boxes_of(unconfirmed), boxes[hi_left])
        if c.fuse_score:
            cost = fuse_score(cost, scores[hi_left])
        matches, u_unc, u_det3 = linear_assignment(cost, c.unconfirmed_match_thresh)
        self._apply(unconfirmed, matches, hi_left, boxes, scores, classes, feats, activated, refound)
        for i in u_unc:
            unconfirmed[i].state = TrackState.REMOVED
            removed.append(unconfirmed[i])

        # 4) new tracks from confident unmatched detections
        for j in hi_left[u_det3]:
            if scores[j] < c.new_track_thresh:
                continue
            t = self._new_track(boxes[j], scores[j], classes[j], j, None if feats is None else feats[j])
            activated.append(t)

        # 5) expire lost tracks
        for t in self.lost:
            if self.frame_id - t.end_frame > self.max_time_lost:
                t.state = TrackState.REMOVED
                removed.append(t)

        tracked = [t for t in self.tracked if t.state == TrackState.TRACKED]
        tracked = _joint(_joint(tracked, activated), refound)
        lost_all = [t for t in _joint(self.lost, lost) if t.state == TrackState.LOST]
        lost_all = [t for t in lost_all if all(t is not u for u in tracked)]
        self.tracked, self.lost = self._dedup(tracked, lost_all)
        out = [t for t in self.tracked if t.is_activated and t.frame_id == self.frame_id]
        if not out:
            return TrackerOutput.empty()
        return TrackerOutput(
            boxes=self._boxes_of(out),
            ids=np.array([t.track_id for t in out], dtype=int),
            scores=np.array([t.score for t in out]),
            classes=np.array([t.cls for t in out], dtype=int),
            det_index=np.array([t.det_index for t in out], dtype=int),
        )

    # ----------------------------------------------------------------- internals
    def _boxes_of(self, tracks: list[Track]) -> np.ndarray:
        if not tracks:
            return np.zeros((0, 4))
        return self._to_boxes(np.stack([t.mean for t in tracks]))

    def _dedup(self, tracked: list[Track], lost: list[Track]) -> tuple[list[Track], list[Track]]:
        """Drop near-duplicate tracked/lost pairs (1 - IoU < 0.15), keeping the longer-lived one."""
        if not tracked or not lost:
            return tracked, lost
        d = iou_distance(self._boxes_of(tracked), self._boxes_of(lost))
        drop_t, drop_l = set(), set()
        for i, j in zip(*np.nonzero(d < 0.15)):
            age_t = tracked[i].frame_id - tracked[i].start_frame
            age_l = lost[j].frame_id - lost[j].start_frame
            if age_t > age_l:
                drop_l.add(int(j))
            else:
                drop_t.add(int(i))
        return (
            [t for i, t in enumerate(tracked) if i not in drop_t],
            [t for j, t in enumerate(lost) if j not in drop_l],
        )

    def _predict(self, tracks: list[Track]) -> None:
        if not tracks:
            return
        mean = np.stack([t.mean for t in tracks])
        cov = np.stack([t.cov for t in tracks])
        # Velocity of the size component is zeroed for tracks that were not observed last frame.
        not_tracked = np.array([t.state != TrackState.TRACKED for t in tracks])
        mean[np.ix_(not_tracked, self._size_velocity)] = 0.0
        mean, cov = self.kf.predict(mean, cov)
        for t, m, p in zip(tracks, mean, cov):
            t.mean, t.cov = m, p

    def _apply(self, tracks, matches, det_rows, boxes, scores, classes, feats, activated, refound) -> None:
        """Kalman-update every matched track with its detection (one batched update)."""
        if len(matches) == 0:
            return
        ts = [tracks[i] for i in matches[:, 0]]
        rows = det_rows[matches[:, 1]]
        mean, cov = self.kf.update(
            np.stack([t.mean for t in ts]), np.stack([t.cov for t in ts]), self._to_measure(boxes[rows])
        )
        for t, m, p, j in zip(ts, mean, cov, rows):
            t.mean, t.cov = m, p
            t.score, t.cls, t.det_index = float(scores[j]), int(classes[j]), int(j)
            t.frame_id = self.frame_id
            if feats is not None:
                t.update_feature(feats[j], getattr(self.cfg, "feature_momentum", 0.9))
            if t.state == TrackState.TRACKED:
                t.tracklet_len += 1
                t.is_activated = True
                activated.append(t)
            else:  # lost (or new-but-lost) track found again: keeps its id
                t.tracklet_len = 0
                t.state = TrackState.TRACKED
                t.is_activated = True
                refound.append(t)

    def _new_track(self, box, score, cls, j, feat) -> Track:
        mean, cov = self.kf.initiate(self._to_measure(box[None]))
        t = Track(mean[0], cov[0], score, cls, j)
        self._next_id += 1
        t.track_id = self._next_id
        t.state = TrackState.TRACKED
        t.frame_id = t.start_frame = self.frame_id
        t.is_activated = self.frame_id == 1
        t.update_feature(feat, 0.0)
        return t


def _joint(a: list[Track], b: list[Track]) -> list[Track]:
    seen = {t.track_id for t in a}
    return a + [t for t in b if t.track_id not in seen]


def _check_detections(boxes, scores, classes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.size == 0:
        boxes = boxes.reshape(0, 4)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise InputError(f"tracker boxes must be (N, 4) x1 y1 x2 y2, got shape {boxes.shape}")
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(scores) != len(boxes):
        raise InputError(f"tracker got {len(boxes)} boxes but {len(scores)} scores; pass one score per box")
    classes = np.zeros(len(boxes), int) if classes is None else np.asarray(classes).astype(int).reshape(-1)
    if len(classes) != len(boxes):
        raise InputError(f"tracker got {len(boxes)} boxes but {len(classes)} classes")
    if not np.all(np.isfinite(boxes)) or not np.all(np.isfinite(scores)):
        raise InputError("tracker boxes and scores must be finite (got NaN or inf)")
    return boxes, scores, classes
