"""`python -m datasets.synth world`: procedural maps + geo-localization sequences, sharded and resumable.

Work is grouped: a *group* is (region, flight, altitude) - one trajectory with its moving targets -
and holds one sequence per condition, all rendered from the same clean frames (the clean render, its
depth and the target ids are computed once per frame and every condition is applied to them; night
adds a render of the emission map). ``--shard i/n`` takes groups ``i, i+n, ...`` of the fixed group
list, so shards are disjoint and together equal the unsharded run; sequences never straddle shards.
Every random stream is seeded from (seed, region, flight, altitude[, condition][, frame]), so any
subset of frames or shards gives the same bytes as the full run.

Layout::

    <out>/maps/<region>/                 save_region (day + night GeoMap, ground.npy, world.json)
    <out>/sequences/<group>_<condition>/ a geo-localization sequence (uavloc/sequence/manifest.py)
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from datasets.geoloc.writer import SequenceWriter, target_lines
from uavloc.errors import ConfigError
from uavloc.geometry import PinholeCamera

from .conditions import CONDITIONS, ConditionRanges, apply_condition, sample_condition
from .flights import FLIGHT_KINDS, FlightConfig, check_limits, make_flight
from .targets import TargetConfig, make_targets, observe, target_mesh
from .world.region import WorldConfig, generate_region, load_region, save_region
from .world.regions import TEST_REGIONS, region_names, region_spec

GENERATOR = "datasets.synth.world"


@dataclass(frozen=True)
class CameraConfig:
    width: int = 640
    height: int = 480
    hfov_deg: float = 60.0

    def camera(self) -> PinholeCamera:
        f = self.width / 2 / np.tan(np.radians(self.hfov_deg) / 2)
        return PinholeCamera(self.width, self.height, f, f, (self.width - 1) / 2, (self.height - 1) / 2)


@dataclass(frozen=True)
class WorldJob:
    """One `world` run."""

    out: str
    regions: tuple[str, ...] = ("swiss_midland",)
    conditions: tuple[str, ...] = ("sunny",)
    altitudes_m: tuple[float, ...] = (200.0,)
    flights: tuple[str, ...] = ("barrel_roll",)
    frames: int = 900
    seed: int = 0
    camera: CameraConfig = field(default_factory=CameraConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    targets: TargetConfig = field(default_factory=TargetConfig)
    ranges: ConditionRanges = field(default_factory=ConditionRanges)
    image_format: str = "png"
    depth_format: str | None = "png16"
    depth_scale_m: float = 0.05
    centre_spread: float = 0.12  # flight centres within this fraction of the map size from its centre
    edge_margin_m: float = (
        300.0  # the camera stays this far inside the map edge (at most a quarter of the map)
    )
    edge_margin_m: float = (
        300.0  # the camera stays this far inside the map edge (at most a quarter of the map)
    )
    near_m: float = 1.0
    far_m: float = 20000.0
    condition_map: dict = field(default_factory=dict)  # region -> conditions (presets that differ per region)

    def __post_init__(self) -> None:
        for c in self.conditions:
            if c not in CONDITIONS:
                raise ConfigError(f"--conditions: unknown {c!r}; choose from {', '.join(CONDITIONS)}")
        for f in self.flights:
            if f not in FLIGHT_KINDS:
                raise ConfigError(f"--flights: unknown {f!r}; choose from {', '.join(FLIGHT_KINDS)}")
        for a in self.altitudes_m:
            if not 100 <= a <= 800:
                raise ConfigError(f"--altitudes: {a} m is outside 100..800 m")
        if self.frames < 1:
            raise ConfigError("--frames must be >= 1")
        for r in self.regions:
            region_spec(r)


def synthcity6_test(out: str, frames: int = 900, seed: int = 0, **kw: Any) -> WorldJob:
    """The SynthCity-6-like test preset: 6 unseen regions x 5 conditions x 2 altitudes (200 m, 500 m).

    As in papers/000 Table 4, the Swiss-like sequences are rendered rainy and the US-like ones cloudy,
    besides foggy, night, sunny and sunset.
    """
    names = tuple(r.name for r in TEST_REGIONS)
    cmap = {
        n: ("fog", "night", "rain" if i < 3 else "cloudy", "sunny", "sunset") for i, n in enumerate(names)
    }
    return WorldJob(
        out, regions=names, conditions=("fog", "night", "rain", "cloudy", "sunny", "sunset"),
        altitudes_m=(200.0, 500.0), frames=frames, seed=seed, condition_map=cmap, **kw,
    )  # fmt: skip


@dataclass(frozen=True)
class Group:
    region: str
    flight: str
    altitude_m: float

    @property
    def name(self) -> str:
        return f"{self.region}_{self.flight}_{int(round(self.altitude_m))}m"

    def key(self, seed: int) -> list[int]:
        return [
            int(seed),
            zlib.crc32(self.region.encode()),
            zlib.crc32(self.flight.encode()),
            int(round(self.altitude_m * 10)),
        ]


def groups(job: WorldJob) -> list[Group]:
    return [Group(r, f, float(a)) for r in job.regions for f in job.flights for a in job.altitudes_m]


def shard_groups(job: WorldJob, shard: tuple[int, int]) -> list[Group]:
    i, n = shard
    return groups(job)[i::n]


def conditions_of(job: WorldJob, region: str) -> tuple[str, ...]:
    return tuple(job.condition_map.get(region, job.conditions))


def region_folder(out: str | Path, region: str) -> Path:
    return Path(out) / "maps" / region


def ensure_region(job: WorldJob, region: str):
    """Load the region's maps, generating and saving them first if needed."""
    folder = region_folder(job.out, region)
    if not (folder / "world.json").is_file():
        save_region(generate_region(region, job.seed, job.world), folder)
    return load_region(folder)


def _jsonable(obj: Any) -> Any:
    import json

    return json.loads(
        json.dumps(obj, default=lambda o: asdict(o) if hasattr(o, "__dataclass_fields__") else str(o))
    )


def run_group(job: WorldJob, group: Group, renderer=None, log=print) -> dict[str, Any]:
    """Render every pending frame of one group's sequences; returns counts and timings."""
    from uavloc.render import Renderer, Scene

    t0 = time.perf_counter()
    conds = conditions_of(job, group.region)
    seq_root = Path(job.out) / "sequences"
    cam = job.camera.camera()
    names = [f"{i:05d}.{job.image_format}" for i in range(job.frames)]
    key = group.key(job.seed)
    rng = np.random.default_rng(key)

    saved = ensure_region(job, group.region)
    frame = saved.frame
    ext = saved.info["extent_m"]
    size = np.array([ext[2] - ext[0], ext[3] - ext[1]])
    centre_xy = (
        np.array([(ext[0] + ext[2]) / 2, (ext[1] + ext[3]) / 2])
        + rng.uniform(-1, 1, 2) * job.centre_spread * size
    )
    ground_ref = float(saved.ground_median)
    middle = np.array([(ext[0] + ext[2]) / 2, (ext[1] + ext[3]) / 2])
    room = float(min(size)) / 2 - float(np.max(np.abs(centre_xy - middle)))
    room -= min(0.25 * float(min(size)), job.edge_margin_m)
    traj = make_flight(
        group.flight,
        job.frames,
        np.array([*centre_xy, ground_ref]),
        group.altitude_m,
        rng,
        job.flight,
        max_radius_m=room,
    )
    check_limits(traj)
    T_cw_all = traj.T_cw()
    tracks = (
        make_targets(saved.roads(), traj.t, centre_xy, saved.ground_z, rng, job.targets)
        if _wants_targets(job)
        else []
    )

    meta_common = {
        "generator": GENERATOR, "region": group.region, "group": group.name, "flight": group.flight,
        "altitude_m": group.altitude_m, "fps": 30.0, "seed": job.seed, "frames_total": job.frames,
        "map": f"../../maps/{group.region}", "flight_meta": _jsonable(traj.meta),
        "world_config": job.world.to_dict(), "targets_config": _jsonable(job.targets),
    }  # fmt: skip
    writers, states = {}, {}
    for c in conds:
        state = sample_condition(c, np.random.default_rng(key + [zlib.crc32(c.encode())]), job.ranges)
        writers[c] = SequenceWriter(
            seq_root / f"{group.name}_{c}", names, frame, cam, job.image_format, job.depth_format, job.depth_scale_m,
            targets=bool(tracks), condition=c, condition_params=state.to_dict(), **meta_common,
        )  # fmt: skip
        states[c] = state
    pending = sorted(set().union(*[set(w.pending()) for w in writers.values()]))
    if not pending:
        for w in writers.values():
            w.finalize()
        return {"group": group.name, "rendered": 0, "seconds": time.perf_counter() - t0}

    own = renderer is None
    ren = renderer or Renderer(cam.width, cam.height)
    day = Scene.from_geomap(saved.day)
    night = Scene.from_geomap(saved.night) if "night" in conds else None
    for tr in tracks:
        day.add_mesh(target_mesh(tr), dynamic=True)
        if night is not None:  # targets emit nothing; they stay dark in the emission render
            night.add_mesh(target_mesh(tr, brightness=0.02), dynamic=True)
    poses_all = [tr.T_world_object() for tr in tracks]
    index = {n: i for i, n in enumerate(names)}
    t_render = 0.0
    try:
        for name in pending:
            i = index[name]
            T_cw = T_cw_all[i]
            poses = {tr.target_id: P[i] for tr, P in zip(tracks, poses_all)}
            t1 = time.perf_counter()
            out = ren.render(day, cam, T_cw, poses, near=job.near_m, far=job.far_m, ids=bool(tracks))
            emission = None
            if night is not None and not writers["night"].is_done(name):
                emission = ren.render(night, cam, T_cw, poses, near=job.near_m, far=job.far_m).rgb
            t_render += time.perf_counter() - t1
            obs = observe(tracks, i, cam, T_cw, out.ids, job.targets.visible_radius_px) if tracks else []
            tl, kl = target_lines(name, frame, obs, tracks, i) if tracks else ([], [])
            enc = next(iter(writers.values())).encode_depth(out.depth) if job.depth_format else None
            for c, w in writers.items():
                if w.is_done(name):
                    continue
                frng = np.random.default_rng(key + [zlib.crc32(c.encode()), i])
                img = apply_condition(
                    states[c], out.rgb, out.depth, cam, T_cw, frng, emission if c == "night" else None
                )
                w.write_frame(
                    name,
                    img,
                    T_cw,
                    t=float(traj.t[i]),
                    depth=out.depth,
                    targets=tl,
                    tracks=kl,
                    encoded_depth=enc,
                )
    finally:
        ren.release_scene(day)
        if night is not None:
            ren.release_scene(night)
        if own:
            ren.close()
    for w in writers.values():
        w.finalize()
    secs = time.perf_counter() - t0
    log(
        f"  {group.name}: {len(pending)} frames x {len(conds)} conditions in {secs:.1f} s (render {t_render:.1f} s)"
    )
    return {"group": group.name, "rendered": len(pending), "seconds": secs, "render_seconds": t_render}


def _wants_targets(job: WorldJob) -> bool:
    t = job.targets
    return (t.vehicles + t.trucks + t.people) > 0


def run_world(job: WorldJob, shard: tuple[int, int] = (0, 1), log=print) -> dict[str, Any]:
    """Generate this shard's maps and sequences; returns a summary."""
    from uavloc.render import Renderer

    todo = shard_groups(job, shard)
    t0 = time.perf_counter()
    results = []
    for region in dict.fromkeys(g.region for g in todo):  # maps first (forked band workers, no GL yet)
        ensure_region(job, region)
    if todo:
        cam = job.camera.camera()
        ren = Renderer(cam.width, cam.height)
        try:
            for g in todo:
                results.append(run_group(job, g, ren, log))
        finally:
            ren.close()
    return {
        "groups": len(todo),
        "frames_rendered": int(sum(r["rendered"] for r in results)),
        "seconds": time.perf_counter() - t0,
        "results": results,
    }


def world_job(
    out: str,
    regions: str | Sequence[str] = "swiss_midland",
    conditions: str | Sequence[str] = "sunny",
    altitudes_m: str | Sequence[float] = (200.0,),
    flights: str | Sequence[str] = "barrel_roll",
    frames: int = 900,
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    hfov_deg: float = 60.0,
    map_size_m: float | None = None,
    origin_deg: Sequence[float] | None = None,
    dsm_res_m: float = 2.0,
    ortho_res_m: float = 0.5,
    workers: int = 1,
    vehicles: int = 6,
    people: int = 6,
    image_format: str = "png",
    depth_format: str | None = "png16",
    preset: str | None = None,
) -> WorldJob:
    """A `WorldJob` from plain options (the CLI's and the data configs'); lists may be comma strings."""

    def names(v):
        return tuple(v.replace(",", " ").split()) if isinstance(v, str) else tuple(v)

    if origin_deg is not None:
        lat, lon, _ = (float(v) for v in origin_deg)
        if not (-90 <= lat <= 90 and -180 <= lon <= 360):
            raise ConfigError(
                f"origin {list(origin_deg)}: latitude must be in -90..90 and longitude in -180..360 degrees"
            )
    world = WorldConfig(
        dsm_res_m=dsm_res_m,
        origin_deg=tuple(float(v) for v in origin_deg) if origin_deg is not None else None,
        size_m=(map_size_m, map_size_m) if map_size_m else None,
        ortho=replace(WorldConfig().ortho, res_m=ortho_res_m, workers=workers),
    )
    common = dict(
        camera=CameraConfig(width, height, hfov_deg), world=world,
        targets=TargetConfig(vehicles=vehicles, trucks=min(vehicles, 1), people=people),
        image_format=image_format, depth_format=depth_format, flights=names(flights),
    )  # fmt: skip
    if preset == "synthcity6-test":
        return synthcity6_test(out, frames=frames, seed=seed, **common)
    if preset is not None:
        raise ConfigError(f"preset {preset!r}: the only preset is synthcity6-test")
    return WorldJob(
        out,
        regions=tuple(region_names(",".join(names(regions)))),
        conditions=names(conditions),
        altitudes_m=tuple(float(a) for a in names(altitudes_m)),
        frames=frames,
        seed=seed,
        **common,
    )


def job_from_args(args) -> WorldJob:
    """Build the job of the CLI arguments (the preset fills what it fixes)."""
    origin = None
    if args.origin:
        try:
            origin = tuple(float(v) for v in args.origin.replace(",", " ").split())
            if len(origin) != 3:
                raise ValueError
        except ValueError:
            raise ConfigError(
                f"--origin {args.origin!r}: give 'lat_deg,lon_deg,h0', e.g. 46.75,7.63,610"
            ) from None
    return world_job(
        args.out, regions=args.regions, conditions=args.conditions, altitudes_m=args.altitudes,
        flights=args.flights, frames=args.frames, seed=args.seed, width=args.width, height=args.height,
        hfov_deg=args.hfov_deg, map_size_m=args.map_size, origin_deg=origin, dsm_res_m=args.dsm_res,
        ortho_res_m=args.ortho_res, workers=args.workers, vehicles=args.vehicles, people=args.people,
        image_format=args.image_format, depth_format=None if args.depth == "none" else args.depth,
        preset=args.preset,
    )  # fmt: skip
