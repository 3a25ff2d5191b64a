"""Asynchronous detect -> track -> triangulate -> PTZ-command pipeline over synchronised camera streams
(papers/001 section 3.8).

Concurrency (threads; onnxruntime and OpenCV release the GIL):

* detection of frame k+1 on every camera is submitted to a worker pool *before* frame k is tracked,
  triangulated and commanded, so detection overlaps the rest;
* commands go through a queue to a sender thread (an HTTP/cURL call to a real PTZ is slow), so a
  slow camera API never stalls detection; a command superseded before it was sent is dropped
  (``command_dropped`` in its log record) rather than queued behind.

Every frame logs its stage latencies in milliseconds: ``detect_ms`` (per camera, and the slowest),
``track_ms``, ``triangulate_ms``, ``command_ms`` (queued -> sent), and ``e2e_ms`` (frame capture ->
command sent, the paper's E2E time). Any detector with ``detect(image)`` returning
``(boxes_xyxy, scores, classes)`` or an object with ``boxes_xyxy/scores/classes`` (``uavloc.detect``'s
``Detections``) plugs in; one detector per camera or one shared.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from uavloc.errors import InputError
from uavloc.ptz.commands import PTZCommand, PTZMount, command_for_target
from uavloc.stereo.rig import CalibratedCamera
from uavloc.stereo.triangulation import associate_and_triangulate
from uavloc.tracking.bytetrack import ByteTracker
from uavloc.tracking.tracks import TrackerOutput

__all__ = ["PipelineConfig", "FrameResult", "StereoTrackingPipeline", "as_boxes_scores_classes"]


def as_boxes_scores_classes(out) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalise a detector's output: a ``(boxes, scores, classes)`` tuple or a ``Detections``-like object."""
    if hasattr(out, "boxes_xyxy"):
        return (
            np.asarray(out.boxes_xyxy, np.float64),
            np.asarray(out.scores, np.float64),
            np.asarray(out.classes),
        )
    try:
        boxes, scores, classes = out
    except (TypeError, ValueError):
        raise InputError(
            f"detector returned {type(out).__name__}; detect(image) must return (boxes, scores, classes) "
            "or an object with boxes_xyxy, scores, classes"
        ) from None
    return np.asarray(boxes, np.float64).reshape(-1, 4), np.asarray(scores, np.float64), np.asarray(classes)


@dataclass(frozen=True)
class PipelineConfig:
    gate_m: float = 0.3  # max gap between the two lines of sight (paper's distance threshold)
    undershoot: float = 0.4  # zoom undershoot factor UF
    zoom_limits: tuple[float, float] = (1.0, 30.0)
    focal_ratios: tuple[float, ...] | None = None  # f_ptz(zoom 1) / f_camera_j; None = 1 (the paper)
    detect_workers: int = 2
    zoom_model: object | None = None  # uavloc.ptz.zoom_control.PTZZoomModel: zoom command + pp correction


@dataclass
class FrameResult:
    index: int
    timestamp_s: float
    tracks: list[TrackerOutput]
    points: np.ndarray  # (K, 3) triangulated targets
    command: PTZCommand | None
    latency_ms: dict = field(default_factory=dict)


class StereoTrackingPipeline:
    """Two or more fixed cameras, one tracker each, triangulation and one PTZ command per frame."""

    def __init__(
        self,
        detectors: Sequence | object,
        cameras: Sequence[CalibratedCamera],
        trackers: Sequence[ByteTracker],
        mount: PTZMount | None = None,
        send: Callable[[PTZCommand], None] | None = None,
        config: PipelineConfig | None = None,
    ):
        n = len(cameras)
        if n < 2:
            raise InputError(f"the stereo pipeline needs at least 2 calibrated cameras, got {n}")
        self.detectors = list(detectors) if isinstance(detectors, (list, tuple)) else [detectors] * n
        if len(self.detectors) != n or len(trackers) != n:
            raise InputError(f"need one detector (or one shared) and one tracker per camera; got {n} cameras")
        self.cameras, self.trackers, self.mount, self.send = list(cameras), list(trackers), mount, send
        self.cfg = config or PipelineConfig()
        self._last_target: np.ndarray | None = None
        self.log: list[dict] = []

    # ------------------------------------------------------------------ stages
    def _detect_all(self, pool: ThreadPoolExecutor, images: Sequence) -> list:
        def one(j: int):
            t0 = time.perf_counter()
            res = as_boxes_scores_classes(self.detectors[j].detect(images[j]))
            return res, 1e3 * (time.perf_counter() - t0)

        return [pool.submit(one, j) for j in range(len(self.cameras))]

    def _choose(self, points: np.ndarray) -> int:
        """Keep the PTZ on one target: nearest to the last commanded point, else the first."""
        if self._last_target is None or len(points) == 1:
            return 0
        return int(np.argmin(np.linalg.norm(points - self._last_target, axis=1)))

    def run(self, frames: Iterable[tuple[float, Sequence]]) -> list[FrameResult]:
        """Process ``(capture_timestamp_s, [image per camera])`` items in order; returns every frame's result.

        Timestamps are only labels here; latencies are measured with ``time.perf_counter``.
        """
        results: list[FrameResult] = []
        sent: queue.Queue = queue.Queue()
        done_at: dict[int, float] = {}
        dropped: list[int] = []

        def sender():
            # Only the newest command matters to a PTZ: when the camera API is slower than the frame
            # rate, stale queued commands are dropped instead of piling up latency.
            while True:
                item = sent.get()
                stop = item is None
                while not stop:
                    try:
                        newer = sent.get_nowait()
                    except queue.Empty:
                        break
                    if newer is None:
                        stop = True
                    else:
                        dropped.append(item[0])
                        item = newer
                if item is not None:
                    k, cmd = item
                    if self.send is not None:
                        self.send(cmd)
                    done_at[k] = time.perf_counter()
                if stop:
                    return

        th = threading.Thread(target=sender, name="ptz-sender", daemon=True)
        th.start()
        it = iter(frames)
        with ThreadPoolExecutor(max_workers=max(self.cfg.detect_workers, len(self.cameras))) as pool:
            nxt = next(it, None)
            futures = None
            if nxt is not None:
                captured = time.perf_counter()
                futures = self._detect_all(pool, nxt[1])
            k = 0
            while nxt is not None:
                ts, cap_k, images_k = nxt[0], captured, nxt[1]
                dets = [f.result() for f in futures]
                # overlap: start detecting frame k+1 before tracking/commanding frame k
                nxt = next(it, None)
                if nxt is not None:
                    captured = time.perf_counter()
                    futures = self._detect_all(pool, nxt[1])
                results.append(self._process(k, ts, cap_k, dets, sent, images_k))
                k += 1
        sent.put(None)
        th.join()
        for r in results:
            if r.index in done_at:
                r.latency_ms["e2e_ms"] = 1e3 * (done_at[r.index] - r.latency_ms.pop("_captured"))
                r.latency_ms["command_ms"] = 1e3 * (done_at[r.index] - r.latency_ms.pop("_queued"))
            else:
                r.latency_ms.pop("_captured", None)
                if r.latency_ms.pop("_queued", None) is not None:
                    r.latency_ms["command_dropped"] = True  # superseded by a newer command before sending
            self.log.append({"frame": r.index, "t": r.timestamp_s, **r.latency_ms})
        return results

    def _process(
        self, k: int, ts: float, captured: float, dets: list, sent: queue.Queue, images
    ) -> FrameResult:
        lat = {"detect_ms": [round(d[1], 3) for d in dets], "_captured": captured}
        lat["detect_max_ms"] = max(lat["detect_ms"])
        t0 = time.perf_counter()
        # real frames (arrays) also feed BoT-SORT's camera-motion compensation; frame numbers do not
        outs = [
            tr.update(*d[0], image=im if isinstance(im, np.ndarray) and im.ndim >= 2 else None)
            for tr, d, im in zip(self.trackers, dets, images)
        ]
        t1 = time.perf_counter()
        # box centres in the project's pixel convention (first pixel centre = 0)
        uvs = [0.5 * (o.boxes[:, :2] + o.boxes[:, 2:]) - 0.5 for o in outs]
        points, index, _ = associate_and_triangulate(self.cameras, uvs, self.cfg.gate_m)
        t2 = time.perf_counter()
        lat["track_ms"], lat["triangulate_ms"] = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
        cmd = None
        if len(points) and self.mount is not None:
            i = self._choose(points)
            X = points[i]
            wh, centres, sizes = [], [], []
            for j, cam in enumerate(self.cameras):
                if index[i, j] >= 0:
                    b = outs[j].boxes[index[i, j]]
                    wh.append((b[2] - b[0], b[3] - b[1]))
                    centres.append(cam.centre)
                    sizes.append((cam.camera.width, cam.camera.height))
            ratios = (
                None if self.cfg.focal_ratios is None else [self.cfg.focal_ratios[j] for j in range(len(wh))]
            )
            cmd = command_for_target(
                self.mount,
                X,
                centres,
                wh,
                sizes,
                self.cfg.undershoot,
                ratios,
                self.cfg.zoom_limits,
                timestamp_s=ts,
                zoom_model=self.cfg.zoom_model,
            )
            self._last_target = X
            lat["_queued"] = time.perf_counter()
            sent.put((k, cmd))
        return FrameResult(k, ts, outs, points, cmd, lat)
