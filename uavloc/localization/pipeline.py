"""Localise a whole flight from files: the Python API behind ``uavloc localize``.

    result = localize_sequence("pilot.onnx", "flights/seq0", out="runs/seq0")
    result.rows[i].T_cw, result.metrics, result.out

Reads the sequence (images, poses as priors/ground truth, timestamps, optional targets), loads the
map it points at (or the one given), renders references with the moderngl renderer in the render
thread, tracks with :class:`FlightTracker`, and writes the outputs (see ``outputs.py``).
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import DataError, InputError
from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.geometry.se3 import se3_exp
from uavloc.localization.extractor import FeatureExtractor, GreyExtractor
from uavloc.localization.flight import FlightConfig, FlightTracker, Frame, FrameRow
from uavloc.localization.localizer import LocalizerConfig
from uavloc.localization.working_size import working_camera
from uavloc.sequence import Sequence

log = logging.getLogger(__name__)


@dataclass
class TargetObservations:
    """Per frame name: target ids [T], pixels [T,2], and ground-truth ENU positions [T,3] (NaN if unknown)."""

    ids: dict[str, np.ndarray] = field(default_factory=dict)
    uv: dict[str, np.ndarray] = field(default_factory=dict)
    truth_enu: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class FlightResult:
    sequence: str
    rows: list[FrameRow]
    origin: LocalFrame
    camera: PinholeCamera
    truth_T_cw: np.ndarray | None
    targets: TargetObservations
    tracking_losses: int
    wall_s: float
    metrics: dict[str, Any] = field(default_factory=dict)
    out: Path | None = None


def read_target_file(path: Path, frame: LocalFrame) -> TargetObservations:
    """``name target_id u v [lon lat alt [visible]]`` lines (the sequence ``targets.txt`` layout)."""
    if not path.is_file():
        raise DataError(f"{path}: missing target file ('name target_id u v [lon lat alt visible]' lines)")
    rows: dict[str, list[tuple[int, float, float, float, float, float]]] = {}
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) not in (4, 7, 8):
            raise DataError(f"{path}:{lineno}: expected 'name target_id u v [lon lat alt [visible]]'")
        if len(parts) == 8 and parts[7] != "1":
            continue  # not visible in this frame: nothing to detect
        try:
            tid, u, v = int(parts[1]), float(parts[2]), float(parts[3])
            lon, lat, alt = (float(x) for x in parts[4:7]) if len(parts) >= 7 else (np.nan,) * 3
        except ValueError:
            raise DataError(f"{path}:{lineno}: target id, u, v, lon, lat, alt must be numbers") from None
        rows.setdefault(parts[0], []).append((tid, u, v, lon, lat, alt))
    obs = TargetObservations()
    for name, items in rows.items():
        a = np.array(items, dtype=np.float64)
        obs.ids[name] = a[:, 0].astype(np.int64)
        obs.uv[name] = a[:, 1:3]
        truth = np.full((len(a), 3), np.nan)
        known = np.all(np.isfinite(a[:, 3:6]), axis=1)
        if known.any():
            truth[known] = frame.to_enu_deg(a[known, 4], a[known, 3], a[known, 5])
        obs.truth_enu[name] = truth
    return obs


def sequence_frames(seq: Sequence, targets: TargetObservations, fps: float) -> list[Frame]:
    """Frames of ``seq`` with their timestamps (or index / fps) and target pixels, decoded on use."""
    ts = seq.timestamps
    frames = []
    for i, name in enumerate(seq.names):
        t = float(ts[i]) if ts is not None and np.isfinite(ts[i]) else i / fps
        frames.append(Frame(i, name, t, None, "", targets.uv.get(name), targets.ids.get(name),
                            load=functools.partial(seq.image, i)))  # fmt: skip
    return frames


def open_map_scene(seq: Sequence, map_path: str | Path | None):
    """The render scene of the sequence's map (manifest ``map`` entry) or of ``map_path``.

    ``map_path``: a GeoMap folder (``manifest.json``), a folder holding one (``geomap/``), or
    ``dsm.tif,orthophoto.tif``.
    """
    from uavloc.map import GeoMap, load_geotiff_map
    from uavloc.render import Scene

    if map_path is None:
        rel = seq.manifest.get("map")
        if rel is None:
            raise DataError(
                f"{seq.folder}: the manifest names no map; pass --map <geomap folder | dsm.tif,ortho.tif>"
            )
        map_path = (seq.folder / rel).resolve()
    text = str(map_path)
    if "," in text:
        dsm, ortho = text.split(",", 1)
        geomap = load_geotiff_map(dsm, ortho)
    else:
        path = Path(text)
        if (path / "geomap" / "manifest.json").is_file():
            path = path / "geomap"
        if not (path / "manifest.json").is_file():
            raise DataError(
                f"{path}: not a map folder (no manifest.json); pass a GeoMap folder or dsm.tif,ortho.tif"
            )
        geomap = GeoMap.load(path)
    return Scene.from_geomap(geomap), geomap


def load_render_scene(sequence: str, map_path: str | None = None):
    """The render scene of ``sequence``'s map (or ``map_path``), by paths: what a render process loads."""
    return open_map_scene(Sequence.open(sequence, check_files=False), map_path)[0]


def make_process_renderer_factory(
    sequence: str | Path,
    map_path: str | Path | None = None,
    near_m: float = 1.0,
    far_m: float = 20000.0,
    device_index: int | None = None,
):
    """Like :func:`make_renderer_factory`, but the renderer lives in a child process (own GIL, own EGL).

    The render thread then only waits on a pipe, so rendering no longer stalls the query features
    and the solve (see ``uavloc/render/process.py``). ``render.close()`` stops the child.
    """

    def factory():
        from uavloc.render.process import RenderProcess

        proc = RenderProcess(
            "uavloc.localization.pipeline:load_render_scene",
            (str(sequence), None if map_path is None else str(map_path)),
            device_index=device_index,  # an EGL device (a GPU) for the child's renderer
        )

        def render(camera: PinholeCamera, T_cw: np.ndarray):
            return proc.render(camera, T_cw, near=near_m, far=far_m)

        render.close = proc.close
        return render

    return factory


def make_renderer_factory(scene, near_m: float = 1.0, far_m: float = 20000.0):
    """A factory the render thread calls to own its EGL context; returns ``render(camera, T_cw)``."""

    def factory():
        from uavloc.render import Renderer

        renderer = Renderer(64, 64)

        def render(camera: PinholeCamera, T_cw: np.ndarray):
            return renderer.render(scene, camera, T_cw, near=near_m, far=far_m)

        return render

    return factory


def initial_pose(
    seq: Sequence, noise_m: float, noise_deg: float, seed: int, T_init: np.ndarray | None = None
) -> np.ndarray:
    """The cold-start prior: ``T_init`` if given, else the first pose of the sequence perturbed by
    ``noise_m`` / ``noise_deg`` (1-sigma per axis; a GNSS-like fix and a compass)."""
    if T_init is not None:
        T_init = np.asarray(T_init, dtype=np.float64)
        if T_init.shape != (4, 4) or not np.all(np.isfinite(T_init)):
            raise InputError(f"T_init must be a finite 4x4 pose, got shape {T_init.shape}")
        return T_init
    rng = np.random.default_rng(seed)
    xi = np.r_[rng.normal(0, np.radians(noise_deg), 3), rng.normal(0, noise_m, 3)]
    return se3_exp(xi) @ seq.T_cw[0]


def localize_sequence(
    model: str | Path | FeatureExtractor | GreyExtractor,
    sequence: str | Path,
    map_path: str | Path | None = None,
    targets: str | Path | None = None,
    out: str | Path | None = None,
    width: int | None = None,
    init_noise_m: float = 5.0,
    init_noise_deg: float = 2.0,
    seed: int = 0,
    max_frames: int | None = None,
    localizer: dict[str, Any] | None = None,
    flight: FlightConfig | None = None,
    plots: bool = True,
    ground_truth: bool = True,
    overlay: str | Path | None = None,
    render_process: bool = True,
    render_device: int | None = None,
) -> FlightResult:
    """Track the camera over ``sequence`` and geolocate its targets; writes outputs under ``out``.

    ``sequence`` poses are the ground truth when ``ground_truth`` (synthetic or surveyed flights) and
    the first one, perturbed, is the prior. ``targets`` defaults to the sequence's ``targets.txt``.
    ``overlay``: also write an AR video (the map rendered at each estimate over the frame).
    ``render_process``: render references in a child process (faster: moderngl holds the GIL while it
    renders) instead of a thread of this one; ``render_device``: its EGL device index (a GPU).
    """
    import time

    from uavloc.localization.evaluate import flight_metrics
    from uavloc.localization.outputs import write_flight

    extractor = model if isinstance(model, FeatureExtractor | GreyExtractor) else FeatureExtractor(model)
    seq = Sequence.open(sequence, check_files=False)
    if max_frames is not None:
        seq.names = seq.names[: int(max_frames)]
        seq.T_cw = seq.T_cw[: int(max_frames)]
        if seq.timestamps is not None:
            seq.timestamps = seq.timestamps[: int(max_frames)]
    camera = working_camera(seq.cameras[0], width, extractor.multiple)
    if targets is not None:
        obs = read_target_file(Path(targets), seq.origin)
    elif (seq.folder / "targets.txt").is_file():
        obs = read_target_file(seq.folder / "targets.txt", seq.origin)
    else:
        obs = TargetObservations()
    scene = None if render_process and overlay is None else open_map_scene(seq, map_path)[0]
    fps = float(seq.manifest.get("fps", 0) or (flight or FlightConfig()).default_fps)
    frames = sequence_frames(seq, obs, fps)
    cfg = LocalizerConfig.from_model(extractor.preprocessing, **{"seed": seed, **(localizer or {})})
    factory = (
        make_process_renderer_factory(seq.folder, map_path, device_index=render_device)
        if render_process
        else make_renderer_factory(scene)
    )
    tracker = FlightTracker(extractor, factory, camera, cfg, flight)
    T0 = initial_pose(seq, init_noise_m, init_noise_deg, seed)
    start = time.perf_counter()
    rows = tracker.run(frames, T0)
    wall = time.perf_counter() - start
    result = FlightResult(
        seq.folder.name, rows, seq.origin, camera, seq.T_cw if ground_truth else None, obs,
        tracker.tracking_losses, wall,
    )  # fmt: skip
    result.metrics = flight_metrics(result)
    if out is not None:
        result.out = write_flight(result, Path(out), plots=plots)
    if overlay is not None:
        from uavloc.localization.overlay import write_overlay_video

        write_overlay_video(result, frames, make_renderer_factory(scene)(), Path(overlay), fps=fps)
    return result
