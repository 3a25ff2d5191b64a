"""Multi-object tracking for the runtime (numpy + OpenCV): ByteTrack, BoT-SORT, and their metrics.

>>> from uavloc.tracking import make_tracker
>>> tracker = make_tracker("botsort")           # or "bytetrack", a YAML path, a dict
>>> out = tracker.update(boxes_xyxy, scores, classes, image=frame)   # once per frame
>>> out.ids, out.boxes

Metrics: :func:`single_target_metrics` (papers/001 NOT/TL/ATL/MR/LTMR) and :func:`mot_metrics`
(MOTA/IDF1 by py-motmetrics, HOTA by TrackEval).
"""

from .botsort import BotSortTracker
from .bytetrack import ByteTracker
from .config import BotSortConfig, ByteTrackConfig, SingleTargetMetricConfig, load_tracker_config
from .motfile import MotRows, read_mot, write_mot
from .run import make_tracker, track_sequence
from .single_target import SingleTargetResult, pool_single_target, single_target_metrics, trajectories
from .tracks import TrackerOutput

__all__ = [
    "BotSortConfig", "BotSortTracker", "ByteTrackConfig", "ByteTracker", "MotRows", "SingleTargetMetricConfig",
    "SingleTargetResult", "TrackerOutput", "load_tracker_config", "make_tracker", "pool_single_target",
    "read_mot", "single_target_metrics", "track_sequence", "trajectories", "write_mot",
]  # fmt: skip
