"""The navigation loop against the wall clock: 200 Hz IMU on the main thread, the visual front end
in a pipeline of worker threads that takes the newest frame whenever it is free.

:func:`run_navigation` processes every frame however long the front end takes; on a companion
computer frames keep coming at 30 Hz whether or not the last one is done. Here the recorded
sensors are replayed at their own rate (``speed`` x): each IMU sample is fed when its time comes,
each frame is offered to the first front-end stage when its time comes, and a frame still waiting
when a newer one arrives is dropped (the ROS ``queue_size=1`` policy: the newest view is the most
useful one). Stages run in their own threads (onnxruntime and numpy release the GIL), joined by
one-slot queues, so a two-stage front end (segmenter | extraction + descriptor) uses two cores.
A stage may run in several threads at once (``stage_workers``): two segmenter threads take
alternate frames, so a segmenter slower than the frame interval still sees every frame when the
cores allow. Frames then stay in order: a later stage drops an item older than one it has already
taken (``frames_stale``), as a camera driver would drop a late frame.
A processed frame enters the filter at its capture time through ``DelayedFusion``'s replay.
With a ``fill`` stage, a frame that would be dropped takes that cheap stand-in for the first stage
instead (the walls from the last segmented frame's masks), so every frame is used; such frames
overtake older ones, and the order checks are off.

What counts as keeping up: every IMU sample processed within a few ms of its time (``imu_lag_s``),
and a bounded frame latency (capture -> update) with frames dropped rather than queued.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import matrix_to_quat
from uavloc.imu.euroc import ImuData

from .maps import FrameSegments
from .pipeline import NavigationResult, Navigator

__all__ = ["CapturedFrame", "run_realtime"]

Stage = Callable[[object], object]


@dataclass
class CapturedFrame:
    """One camera frame as a driver delivers it: capture time (s, the IMU's clock) and decoded images."""

    t: float
    rgb: np.ndarray
    depth_m: np.ndarray


_EMPTY = object()  # a take or put that timed out


class _NewestSlot:
    """Holds at most one item; putting a new one replaces (drops) a waiting one."""

    def __init__(self):
        self._item = _EMPTY
        self._cond = threading.Condition()
        self.dropped = 0

    def put(self, item):
        """Holds ``item``; returns the item it replaced (``_EMPTY`` when none waited)."""
        with self._cond:
            replaced = self._item
            self.dropped += int(replaced is not _EMPTY)
            self._item = item
            self._cond.notify()
            return replaced

    def take(self, timeout: float):
        """The waiting item, or ``_EMPTY`` after ``timeout`` s without one."""
        with self._cond:
            if self._item is _EMPTY:
                self._cond.wait(timeout)
            item, self._item = self._item, _EMPTY
            return item


def _queue_take(q: queue.Queue) -> Callable[[float], object]:
    def take(timeout: float):
        try:
            return q.get(timeout=timeout)
        except queue.Empty:
            return _EMPTY

    return take


@dataclass
class _Failure:
    error: Exception


@dataclass
class _Item:
    """A frame's payload between stages, with the frame's offer order (frames must stay in order)."""

    index: int
    payload: object


class _Order:
    """Shared by a stage's workers: the newest frame index taken; an older item is stale (``strict``;
    otherwise every item is admitted, for a front end whose frames may overtake each other)."""

    def __init__(self, strict: bool = True):
        self._lock = threading.Lock()
        self._newest = -1
        self.stale = 0
        self.strict = strict

    def admit(self, index: int) -> bool:
        with self._lock:
            if self.strict and index < self._newest:
                self.stale += 1
                return False
            self._newest = index
            return True


class _Worker(threading.Thread):
    """Runs one stage on every item it takes until ``stop``; records its busy seconds; forwards errors."""

    def __init__(self, fn: Stage, take: Callable[[float], object], out: queue.Queue, stop: threading.Event,
                 name: str, niceness: int = 0, order: _Order | None = None):  # fmt: skip
        super().__init__(name=name, daemon=True)
        self.fn, self._take, self._out, self._halt = fn, take, out, stop
        self.niceness = int(niceness)
        self._order = order  # None: the first stage (its slot already hands out the newest frame)
        self.busy_s = 0.0
        self.items = 0

    def run(self) -> None:
        if self.niceness:
            try:  # Linux: per-thread nice value; elsewhere the workers keep the caller's priority
                os.setpriority(
                    os.PRIO_PROCESS,
                    threading.get_native_id(),
                    os.getpriority(os.PRIO_PROCESS, 0) + self.niceness,
                )
            except (AttributeError, OSError):
                pass
        while not self._halt.is_set():
            item = self._take(0.05)
            if item is _EMPTY:
                continue
            if isinstance(item, _Item) and self._order is not None and not self._order.admit(item.index):
                continue  # a sibling worker of the previous stage finished a newer frame first
            start = time.perf_counter()
            try:
                out = item if isinstance(item, _Failure) else _Item(item.index, self.fn(item.payload))
            except Exception as exc:  # handed down to the main thread, which re-raises it
                out = _Failure(exc)
            self.busy_s += time.perf_counter() - start
            self.items += 1
            while not self._halt.is_set():  # back-pressure: waits while the next stage is busy
                try:
                    self._out.put(out, timeout=0.05)
                    break
                except queue.Full:
                    continue
            if isinstance(out, _Failure):
                return


def run_realtime(
    navigator: Navigator,
    imu: ImuData,
    t_imu: np.ndarray,
    frames: Sequence[CapturedFrame],
    stages: Sequence[Stage],
    speed: float = 1.0,
    worker_niceness: int = 0,
    stage_workers: Sequence[int] | None = None,
    fill: Stage | None = None,
) -> NavigationResult:
    """Replay ``imu`` (body frame, times ``t_imu`` s) and ``frames`` against the wall clock through
    the front-end ``stages`` (the first takes a :class:`CapturedFrame`, the last returns
    :class:`FrameSegments` with descriptors) into ``navigator`` (initialised).

    ``speed`` > 1 replays faster than recorded (a slower machine's budget). ``worker_niceness`` > 0
    lowers the front-end threads' priority (Linux) so that the IMU and filter thread runs first
    when three threads share two cores; on the 2-core box 5 trimmed the IMU lag's p99 from 15-18 to
    13-16 ms and cost 1-2 processed frames/s (``benchmarks/navigation_realtime.py --worker-niceness``),
    so it is off by default. ``stage_workers`` gives the threads of each stage (default one each; the
    stage's callable must then be safe to call from several threads, as an onnxruntime session is).
    ``fill``: a cheap stand-in for the first stage, in its own thread, for the frames the first stage
    is too busy to take (a newer frame arrived while one waited): its output joins the second
    stage's input instead of the frame being dropped (``SegmentFrontEnd.stages``: the walls from the
    last segmented frame's masks on this frame's depth). Frames then reach the filter out of order,
    and ``DelayedFusion`` replays each at its capture time.
    ``stats`` adds
    ``frames_offered``, ``frames_processed``, ``frames_dropped``, ``frames_stale`` (overtaken between
    stages), ``frames_filled`` (through ``fill``; its busy ms per frame in ``fill_ms``), ``latency_s`` (capture -> update
    applied: median, p95, max), ``imu_lag_s`` (sample time -> processed, in sensor seconds:
    median, p99, max), ``stage_ms`` (mean busy ms per frame of each stage) and ``processed_hz``.
    """
    if navigator.ekf.state is None:
        raise InputError("initialise the navigator (initial pose) before running it")
    if not stages:
        raise InputError("run_realtime needs at least one front-end stage")
    if not speed > 0:
        raise InputError(f"speed={speed}: must be > 0")
    counts = [1] * len(stages) if stage_workers is None else [int(k) for k in stage_workers]
    if len(counts) != len(stages) or min(counts) < 1:
        raise InputError(f"stage_workers={stage_workers}: one count >= 1 per stage ({len(stages)} stages)")
    t_imu = np.asarray(t_imu, dtype=np.float64)
    frames = sorted(frames, key=lambda f: f.t)
    first = _NewestSlot()
    links = [queue.Queue(maxsize=1) for _ in stages]  # stage k -> stage k+1; the last -> main thread
    stop = threading.Event()
    strict = fill is None  # filled frames overtake the ones the first stage is still working on
    orders = [None] + [_Order(strict) for _ in stages[1:]]
    last_order = _Order(strict)  # the main thread applies frames in order too
    workers = [
        _Worker(
            fn,
            first.take if k == 0 else _queue_take(links[k - 1]),
            links[k],
            stop,
            f"frontend-{k}.{w}",
            worker_niceness,
            orders[k],
        )  # fmt: skip
        for k, fn in enumerate(stages)
        for w in range(counts[k])
    ]
    overflow = _NewestSlot()  # frames the first stage was too busy to take, for ``fill``
    if fill is not None:
        workers.append(_Worker(fill, overflow.take, links[0], stop, "frontend-fill", worker_niceness))
    for w in workers:
        w.start()
    results = links[-1]
    n = len(t_imu)
    p, v, ba, bg, sp = (np.empty((n, 3)) for _ in range(5))
    Rs = np.empty((n, 3, 3))
    lag = np.empty(n)
    rows: list[dict] = []
    latencies: list[float] = []
    t0 = float(t_imu[0])
    wall0 = time.perf_counter()

    def now() -> float:
        return t0 + (time.perf_counter() - wall0) * speed

    state = {"i": 0}  # next IMU sample

    def feed_imu() -> None:
        """Every IMU sample whose time has come, in order."""
        i, clock = state["i"], now()
        while i < n and t_imu[i] <= clock:
            navigator.add_imu(float(t_imu[i]), imu.gyro[i], imu.accel[i])
            s = navigator.ekf.state
            p[i], v[i], Rs[i], ba[i], bg[i] = s.p, s.v, s.R, s.ba, s.bg
            sp[i] = np.sqrt(np.diag(s.P)[0:3])
            lag[i] = now() - t_imu[i]
            i += 1
        state["i"] = i

    def apply(item) -> None:
        # the IMU first: a frame captured after the last fed sample would move the filter past
        # samples still to come
        feed_imu()
        if isinstance(item, _Failure):
            raise item.error
        if not last_order.admit(item.index):
            return
        item = item.payload
        if not isinstance(item, FrameSegments):
            raise InputError(f"the last front-end stage returned {type(item).__name__}, not FrameSegments")
        if item.t < navigator.fusion.oldest_time:
            navigator.fusion.dropped_late += 1
            return
        row = navigator.add_frame(item)
        row["latency_s"] = now() - item.t
        latencies.append(row["latency_s"])
        rows.append(row)

    j = 0
    try:
        while state["i"] < n:
            clock = now()
            while j < len(frames) and frames[j].t <= clock:
                replaced = first.put(_Item(j, frames[j]))
                if fill is not None and replaced is not _EMPTY:
                    overflow.put(replaced)
                j += 1
            while True:  # every processed frame waiting
                try:
                    apply(results.get_nowait())
                except queue.Empty:
                    break
            feed_imu()
            if state["i"] >= n:
                break
            nxt = t_imu[state["i"]] if j >= len(frames) else min(t_imu[state["i"]], frames[j].t)
            wait = (nxt - now()) / speed
            if wait > 0:
                try:  # wakes early when a processed frame arrives
                    apply(results.get(timeout=wait))
                except queue.Empty:
                    pass
    finally:
        stop.set()
        for w in workers:
            w.join()
    wall = time.perf_counter() - wall0
    res = NavigationResult(t_imu, p, v, matrix_to_quat(Rs), ba, bg, sp, rows)
    res.finalise_diagnostics()
    span = float(t_imu[-1] - t_imu[0]) if n > 1 else float("nan")
    offered = j
    res.stats = {
        "wall_s": wall, "speed": float(speed), "imu_samples": n, "frames_offered": offered,
        "frames_processed": len(rows),
        "frames_dropped": overflow.dropped if fill is not None else first.dropped,
        "frames_filled": workers[-1].items if fill is not None else 0,
        "frames_stale": sum(o.stale for o in orders[1:]) + last_order.stale,
        "processed_hz": len(rows) / span if span > 0 else float("nan"),
        "latency_s": _quantiles(np.asarray(latencies), (50, 95, 100)),
        "imu_lag_s": _quantiles(lag, (50, 99, 100)),
        "stage_ms": _stage_ms(workers, counts),
        "fill_ms": _stage_ms(workers[-1:], [1])[0] if fill is not None else float("nan"),
        "spd_repairs": navigator.ekf.spd_repairs, "replays": navigator.fusion.replays,
        "dropped_late": navigator.fusion.dropped_late,
    }  # fmt: skip
    return res


def _stage_ms(workers: list[_Worker], counts: list[int]) -> list[float]:
    """Mean busy ms per item of each stage, over its workers."""
    out, k = [], 0
    for n in counts:
        group = workers[k : k + n]
        out.append(1000.0 * sum(w.busy_s for w in group) / max(sum(w.items for w in group), 1))
        k += n
    return out


def _quantiles(values: np.ndarray, qs: tuple[int, ...]) -> dict[str, float]:
    names = {50: "median", 95: "p95", 99: "p99", 100: "max"}
    if len(values) == 0:
        return {names[q]: float("nan") for q in qs}
    return {names[q]: float(np.percentile(values, q)) for q in qs}
