"""Ego-pose tracking over a flight: a render thread and a localisation thread, as papers/000 section 1.3.

The render thread renders the reference view of frame ``i`` (RGB + depth) at the motion model's
prediction made from the estimate of frame ``i - lag`` (a fixed lag, 2 by default), extracts its
features and samples its anchors; the localisation thread runs JNGO from the prediction made from
frame ``i - 1``; query-feature threads extract the query features ahead (they need no pose). With
``reference_every = K > 1`` a reference serves up to K frames: scheduled references (frames 0, K,
2K, ...) render ahead, from the estimate ``lag + K - 1`` back, while the reused frames are solved,
and a reference is re-rendered early, within ``lag``, after a rejection, a move or a turn. Outputs
come out in frame order whatever the speed of any thread: hand-overs are bounded queues in frame
order, and every decision reads estimates at fixed frame offsets that the localisation thread has
always published before it asks for the reference that needs them (no cycle, no deadlock, and rows
that do not depend on timing). A frame that cannot be read, a render that fails, or an estimate
that is rejected gets a row with the reason, the motion prediction as its pose, and widens the
next search.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from uavloc.errors import InputError, UavlocError
from uavloc.geometry import PinholeCamera
from uavloc.localization.extractor import FeatureExtractor, Pyramid
from uavloc.localization.localizer import FrameLocalizer, LocalizerConfig, PreparedReference
from uavloc.localization.motion import ConstantVelocity
from uavloc.localization.sampling import prior_gate
from uavloc.localization.targets import STATUS_REASONS, lift_pixels
from uavloc.localization.working_size import to_working

log = logging.getLogger(__name__)

RenderFn = Callable[[PinholeCamera, np.ndarray], Any]  # (camera, T_cw) -> object with .rgb, .depth


@dataclass
class FlightConfig:
    """How the tracker runs; every number a user may tune."""

    lag: int = 2  # frames between the estimate a reference is rendered from and its query
    queue_size: int = 2  # rendered references waiting for the localiser
    # While tracking, a solution further than this from the motion prediction is not taken (the
    # lowest-cost one within it is; none within it is a rejection). Not tighter: the prediction
    # extrapolates a velocity from two noisy estimates 33 ms apart, so at 500 m it is metres off on
    # a right track (measured: a bound of 8 m / 4 deg + 30 per second since the last accepted frame
    # rejected right solves and lost clear flights; iowa_grid held-out R@5m5deg 0.81 -> 0.46).
    max_jump_m: float = 30.0
    max_jump_deg: float = 20.0
    # Share of the last velocity the motion model extrapolates (1 = constant velocity, 0 = constant
    # position). Half: the velocity is the difference of two noisy estimates 33 ms apart, and at full
    # weight its noise feeds back into the next prior (`uavloc evaluate` on the 8 held-out iowa_grid
    # flights, pilot128n: R@1m1deg 0.39 -> 0.49, median 1.44 -> 1.04 m; docs/localization.md).
    velocity_damping: float = 0.5
    # Error bound of the cold-start prior (``T_init``: a GNSS fix and a compass): until a frame is
    # accepted, a solution further than this from it is not taken, however low its cost (about 4
    # sigma of the default 5 m / 2 deg prior). A wide search also finds wrong basins that fog or
    # night render cheaper than the right one; the prior rules them out.
    init_gate_m: float = 20.0
    init_gate_deg: float = 8.0
    lost_after: int = 5  # consecutive rejections that count as one tracking loss
    render_timeout_s: float = 60.0  # a render slower than this is reported as failed, never awaited forever
    default_fps: float = 10.0  # frame rate assumed when the sequence has no timestamps
    # A reference render serves up to this many consecutive queries (1 = render every frame, as the
    # paper). Its anchors are 3D points, so an older reference stays valid while the view overlaps;
    # it is re-rendered early (from the estimate ``lag`` frames back) after a rejection or when the
    # prediction moves or turns past the limits below. Rendering is the costliest stage on a CPU
    # (llvmpipe); 6 makes a 2-core CPU real-time at no measured accuracy cost (docs/localization.md).
    reference_every: int = 6
    reference_max_shift_m: float = 25.0
    reference_max_turn_deg: float = 8.0
    # Extract query features ahead of the solve (they do not depend on the pose), in this many
    # threads taking frames in turn (0 = in the solving thread). On a CPU the query features are the
    # costliest per-frame stage, so two extract frames i and i+1 side by side while cores are free.
    query_workers: int = 2

    def __post_init__(self) -> None:
        """Refuse values the tracker cannot run with (it clamped ``lag`` and ``reference_every`` to 1 before)."""
        checks = (
            ("lag", "--lag", self.lag >= 1, ">= 1 (default 2)"),
            (
                "reference_every",
                "--reference-every",
                self.reference_every >= 1,
                ">= 1 (1: render every frame)",
            ),
            ("queue_size", None, self.queue_size >= 1, ">= 1"),
            ("lost_after", None, self.lost_after >= 1, ">= 1"),
            ("query_workers", None, self.query_workers >= 0, ">= 0 (0: extract in the solving thread)"),
            ("velocity_damping", None, 0.0 <= self.velocity_damping <= 1.0, "in [0, 1]"),
        )
        for name, flag, ok, rule in checks:
            if not ok:
                where = f" ({flag})" if flag else ""
                raise InputError(f"FlightConfig.{name}={getattr(self, name)}{where}: must be {rule}")
        for name in ("max_jump_m", "max_jump_deg", "init_gate_m", "init_gate_deg", "render_timeout_s",
                     "default_fps", "reference_max_shift_m", "reference_max_turn_deg"):  # fmt: skip
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"FlightConfig.{name}={value}: must be a finite number > 0")


@dataclass
class Frame:
    """One query frame as the pipeline receives it: decoded (``image``) or decoded on use (``load``).

    ``image`` and ``load`` both None = dropped; ``error`` says why. A ``load`` that raises a
    :class:`UavlocError` marks the frame unreadable (a corrupt file). Loading on use keeps a long
    flight from sitting decoded in memory.
    """

    index: int
    name: str
    timestamp: float
    image: np.ndarray | None
    error: str = ""
    targets: np.ndarray | None = None  # [T,2] pixels (at the frame's own size) to geolocate
    target_ids: np.ndarray | None = None
    load: Callable[[], np.ndarray] | None = None

    def read(self) -> tuple[np.ndarray | None, str]:
        """(image, error): the image if there is one, else None and why not."""
        if self.error:
            return None, self.error
        if self.image is not None:
            return self.image, ""
        if self.load is None:
            return None, "no image"
        try:
            return self.load(), ""
        except UavlocError as exc:
            return None, f"image unreadable or missing: {exc}"


@dataclass
class FrameRow:
    """The defined output of every frame."""

    index: int
    name: str
    timestamp: float
    T_cw: np.ndarray
    accepted: bool
    reason: str
    cost: float
    valid_fraction: float
    wide_search: bool
    timings_ms: dict[str, float] = field(default_factory=dict)
    T_ref: np.ndarray | None = None
    target_ids: np.ndarray | None = None
    target_uv: np.ndarray | None = None  # pixels at the frame's own size
    targets_enu: np.ndarray | None = None  # [T,3], NaN where not lifted
    target_reasons: list[str] = field(default_factory=list)
    published_s: float = float("nan")  # time.perf_counter() when the row came out (steady-state frame rate)
    T_solved: np.ndarray | None = None  # the optimiser's answer, accepted or not (None: nothing solved)
    prior_cost: float = float("nan")  # cost at the prediction before any step (see FrameEstimate)
    agreement: int = 0


@dataclass
class _Reference:
    index: int
    T_ref: np.ndarray
    rgb: np.ndarray | None
    depth: np.ndarray | None
    prepared: PreparedReference | None
    error: str
    render_ms: float
    extract_ms: float
    reused: bool = False


@dataclass
class _Query:
    index: int
    pyramid: Pyramid | None
    error: str
    image_hw: tuple[int, int] | None
    started: float  # perf_counter when its extraction began: the frame's arrival for the latency
    extract_ms: float


class FlightTracker:
    """Run the dual-thread tracker over frames; ``run`` returns one :class:`FrameRow` per frame, in order."""

    def __init__(
        self,
        extractor: FeatureExtractor,
        make_render: Callable[[], RenderFn],
        camera: PinholeCamera,
        localizer: LocalizerConfig,
        config: FlightConfig | None = None,
    ):
        self.extractor = extractor
        self.make_render = make_render  # called inside the render thread: GL contexts are per thread
        self.camera = camera
        self.localizer = FrameLocalizer(localizer, extractor.strides)
        self.config = config or FlightConfig()
        self.tracking_losses = 0

    # ----------------------------------------------------------------- threads
    def run(self, frames: Iterable[Frame], T_init: np.ndarray, n_frames: int | None = None) -> list[FrameRow]:
        frames = list(frames)
        cfg = self.config
        every, lag = int(cfg.reference_every), int(cfg.lag)
        # Scheduled references (frames 0, K, 2K, ...) render ahead, from the estimate K - 1 frames
        # further back, while the reused frames are solved; an early re-render (a rejection, a move)
        # is decided within the paper's lag. Every decision reads estimates at fixed frame offsets
        # only, so the rows do not depend on which thread is faster.
        lag_ahead = lag + every - 1
        published: list[FrameRow] = []
        snapshots: list[tuple[ConstantVelocity, bool]] = []  # (motion model, accepted) after each frame
        cond = threading.Condition()
        references: queue.Queue[_Reference | BaseException] = queue.Queue(
            maxsize=max(1, cfg.queue_size, every + 1)
        )
        n_query = max(0, int(cfg.query_workers))
        queries: list[queue.Queue[_Query | BaseException]] = [
            queue.Queue(maxsize=max(1, cfg.queue_size)) for _ in range(n_query)
        ]  # worker w extracts frames w, w + n, ...: taking them in turn keeps frame order
        stop = threading.Event()

        def snapshot(j: int) -> tuple[ConstantVelocity, bool] | None:
            """Motion model and acceptance after frame ``j`` (None for j < 0), once it exists."""
            if j < 0:
                return None
            with cond:
                while len(snapshots) <= j and not stop.is_set():
                    cond.wait(0.1)
                return snapshots[j] if len(snapshots) > j else None

        def put(q: queue.Queue, item: Any) -> None:
            while not stop.is_set():
                try:
                    q.put(item, timeout=0.1)
                    return
                except queue.Full:
                    continue

        # One thread owns the renderer (GL contexts are per thread) and runs render jobs in order.
        renderer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="uavloc-render")
        render_fn: dict[str, Any] = {}

        def open_render() -> None:
            render_fn["render"] = self.make_render()

        def close_render() -> None:
            close = getattr(render_fn.get("render"), "close", None)  # a render process, for one
            if close is not None:
                close()

        def predicted(snap: tuple[ConstantVelocity, bool] | None, t: float) -> np.ndarray:
            model = snap[0] if snap is not None else None
            return T_init if model is None or not model.ready else model.predict(t)

        def reference_job(index: int, T_ref: np.ndarray) -> _Reference:
            return self._render_reference(render_fn["render"], index, T_ref)

        def schedule_worker() -> None:
            try:
                renderer.submit(open_render).result()
                last: _Reference | None = None
                pending: dict[int, Future] = {}
                for frame in frames:
                    i = frame.index
                    if stop.is_set():
                        return
                    if i % every == 0:  # a scheduled reference: prefetched, or rendered now
                        job = pending.pop(i, None)
                        if job is None:
                            snap = snapshot(i - lag_ahead)
                            job = renderer.submit(reference_job, i, predicted(snap, frame.timestamp))
                        item = job.result()
                    else:
                        snap = snapshot(i - lag)
                        T_pred = predicted(snap, frame.timestamp)
                        if last is not None and self._reuse(last, i, T_pred, snap):
                            item = replace(last, index=i, render_ms=0.0, extract_ms=0.0, reused=True)
                        else:  # early: the frame the prediction comes from was rejected, or it moved
                            item = renderer.submit(reference_job, i, T_pred).result()
                    if not item.reused:
                        last = item if not item.error else None
                    nxt = (i // every + 1) * every
                    if every > 1 and nxt < len(frames) and nxt not in pending and nxt - lag_ahead <= i - lag:
                        snap = snapshot(nxt - lag_ahead)  # already published: no wait
                        pending[nxt] = renderer.submit(
                            reference_job, nxt, predicted(snap, frames[nxt].timestamp)
                        )
                    if stop.is_set():
                        return
                    put(references, item)
            except BaseException as exc:  # surfaced in the caller's thread
                references.put(exc)

        def query_worker(w: int) -> None:
            try:
                for frame in frames[w::n_query]:
                    if stop.is_set():
                        return
                    put(queries[w], self._extract_query(frame))
            except BaseException as exc:
                queries[w].put(exc)

        threads = [threading.Thread(target=schedule_worker, name="uavloc-references", daemon=True)]
        for w in range(n_query):
            threads.append(
                threading.Thread(target=query_worker, args=(w,), name=f"uavloc-features-{w}", daemon=True)
            )
        for thread in threads:
            thread.start()
        motion = ConstantVelocity(damping=float(cfg.velocity_damping))
        rejects, losses = 0, 0
        try:
            for frame in frames:
                query = None if n_query else self._extract_query(frame)
                t_wait = time.perf_counter()
                ref = self._take(references, frame, "reference render", "the renderer is stuck")
                if query is None:
                    query = self._take(
                        queries[frame.index % n_query],
                        frame,
                        "query features",
                        "the feature extractor is stuck",
                    )
                wait_ms = (time.perf_counter() - t_wait) * 1e3
                row = self._localize(frame, query, ref, motion, T_init, rejects > 0 or frame.index == 0)
                row.timings_ms.update(
                    wait_ms=wait_ms,
                    render_ms=ref.render_ms,
                    extract_ref_ms=ref.extract_ms,
                    extract_query_ms=query.extract_ms,
                    reference_reused=float(ref.reused),
                    latency_ms=(time.perf_counter() - query.started) * 1e3,  # frame handed in -> pose out
                )
                if row.accepted:
                    motion.update(frame.timestamp, row.T_cw)
                    rejects = 0
                else:
                    rejects += 1
                    if rejects == cfg.lost_after:
                        losses += 1
                        log.warning("tracking lost at frame %s (%d rejections in a row)", frame.name, rejects)
                if not row.accepted:
                    log.info("frame %s rejected: %s", frame.name, row.reason)
                row.published_s = time.perf_counter()
                published.append(row)
                with cond:
                    snapshots.append((motion.copy(), row.accepted))
                    cond.notify_all()
        finally:
            stop.set()
            with cond:
                cond.notify_all()
            for thread in threads:
                thread.join(timeout=5.0)
            renderer.submit(close_render)
            renderer.shutdown(wait=True, cancel_futures=True)
        self.tracking_losses = losses
        return published

    def _render_reference(self, render: RenderFn, index: int, T_ref: np.ndarray) -> _Reference:
        """Render, extract and prepare the reference of frame ``index`` (its anchors drawn from its own seed)."""
        t0 = time.perf_counter()
        rgb = depth = prepared = None
        error = ""
        try:
            out = render(self.camera, T_ref)
            rgb, depth = out.rgb, out.depth
        except UavlocError as exc:
            error = f"render failed: {exc}"
        t1 = time.perf_counter()
        if not error:
            if not np.any(depth > 0):
                error = "reference render is empty (the map does not cover this view)"
            else:
                pyramid = self.extractor([rgb])[0]
                rng = np.random.default_rng([int(self.localizer.config.seed), int(index)])
                prepared = self.localizer.prepare(pyramid, rgb, depth, self.camera, T_ref, rng)
        t2 = time.perf_counter()
        return _Reference(index, T_ref, rgb, depth, prepared, error, (t1 - t0) * 1e3, (t2 - t1) * 1e3)

    def _take(self, q: queue.Queue, frame: Frame, what: str, stuck: str) -> Any:
        """The next item of a worker's queue, which must be ``frame``'s (outputs never reorder)."""
        timeout = self.config.render_timeout_s
        try:
            item = q.get(timeout=timeout)
        except queue.Empty:
            raise UavlocError(
                f"frame {frame.name}: no {what} within {timeout:g} s; {stuck} "
                "(raise FlightConfig.render_timeout_s for a slow machine)"
            ) from None
        if isinstance(item, BaseException):
            raise item
        if item.index != frame.index:  # cannot happen with ordered queues; never emit out of order
            raise RuntimeError(f"{what} {item.index} arrived for frame {frame.index}")
        return item

    def _reuse(
        self, last: _Reference, index: int, T_pred: np.ndarray, snap: tuple[ConstantVelocity, bool] | None
    ) -> bool:
        """Whether the last reference may serve frame ``index`` instead of a new render."""
        cfg = self.config
        if index - last.index >= int(cfg.reference_every) or (snap is not None and not snap[1]):
            return False  # too old, or the frame the prediction comes from was rejected
        near = prior_gate(last.T_ref, cfg.reference_max_shift_m, cfg.reference_max_turn_deg)
        return bool(near(T_pred[None])[0])

    def _extract_query(self, frame: Frame) -> _Query:
        t0 = time.perf_counter()
        image, error = frame.read()
        pyramid = None if image is None else self.extractor([to_working(image, self.camera)])[0]
        hw = None if image is None else (int(image.shape[0]), int(image.shape[1]))
        return _Query(frame.index, pyramid, error, hw, t0, (time.perf_counter() - t0) * 1e3)

    # ----------------------------------------------------------------- one frame
    def _localize(
        self,
        frame: Frame,
        query: _Query,
        ref: _Reference,
        motion: ConstantVelocity,
        T_init: np.ndarray,
        wide: bool,
    ) -> FrameRow:
        cfg = self.config
        T_pred = motion.predict(frame.timestamp) if motion.ready else T_init
        base = dict(index=frame.index, name=frame.name, timestamp=frame.timestamp, wide_search=wide)
        if query.pyramid is None:
            return FrameRow(**base, T_cw=T_pred, accepted=False, reason=query.error or "no image", cost=np.inf,
                            valid_fraction=0.0, T_ref=ref.T_ref)  # fmt: skip
        if ref.error:
            return FrameRow(**base, T_cw=T_pred, accepted=False, reason=ref.error, cost=np.inf, valid_fraction=0.0,
                            T_ref=ref.T_ref)  # fmt: skip
        t1 = time.perf_counter()
        gate = (cfg.max_jump_m, cfg.max_jump_deg) if motion.ready else (cfg.init_gate_m, cfg.init_gate_deg)
        est = self.localizer.solve(query.pyramid, ref.prepared, T_pred, wide, gate)
        t2 = time.perf_counter()
        reason = est.reason
        accepted = not reason
        T_out = est.T_cw if accepted else T_pred
        lifted = {}
        if frame.targets is not None and len(frame.targets):
            lifted = self._lift_targets(frame, query.image_hw, T_out, ref, accepted)
        t3 = time.perf_counter()
        return FrameRow(
            **base,
            T_cw=T_out,
            accepted=accepted,
            reason=reason,
            cost=est.cost,
            valid_fraction=est.valid_fraction,
            timings_ms={"lm_ms": (t2 - t1) * 1e3, "targets_ms": (t3 - t2) * 1e3},
            T_ref=ref.T_ref,
            T_solved=est.T_cw,
            prior_cost=est.prior_cost,
            agreement=est.agreement,
            **lifted,
        )

    def _lift_targets(
        self, frame: Frame, image_hw: tuple[int, int], T_cw: np.ndarray, ref: _Reference, accepted: bool
    ) -> dict[str, Any]:
        """Target pixels lifted with the rendered surface at the estimated pose (none from a rejected pose)."""
        uv = np.asarray(frame.targets, dtype=np.float64).reshape(-1, 2)
        h, w = image_hw
        sx, sy = self.camera.width / w, self.camera.height / h
        uv_work = np.stack([(uv[:, 0] + 0.5) * sx - 0.5, (uv[:, 1] + 0.5) * sy - 0.5], -1)
        if accepted:
            enu, status = lift_pixels(uv_work, self.camera, T_cw, ref.depth, ref.T_ref)
            reasons = [STATUS_REASONS[int(s)] for s in status]
        else:
            enu = np.full((len(uv), 3), np.nan)
            reasons = ["pose of this frame rejected"] * len(uv)
        return dict(target_ids=frame.target_ids, target_uv=uv, targets_enu=enu, target_reasons=reasons)
