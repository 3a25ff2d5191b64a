"""One procedural region end to end: plan -> terrain, trees, DSM, orthophoto, night emission, building meshes
-> `uavloc.map.GeoMap` (day, and a night twin whose "ortho" is the emission map), saved with a
``world.json`` that keeps the vectors later stages need (roads for ground targets, the runway).

On disk (``save_region``)::

    <folder>/geomap/       GeoMap.save: manifest.json, dsm.npy, ortho.npy, mesh_000.npz (buildings)
    <folder>/night/        the same geometry with the emission textures (lamps, lit windows, runway lights)
    <folder>/ground.npy    bare-earth heights on the DSM grid (where vehicles drive; the DSM has trees)
    <folder>/world.json    format, region spec, seed, config, origin, roads, runway, counts (no timings:
                           the folder is byte-identical for the same inputs)

The folder is written under a temporary name and renamed into place, so a region folder is always
complete and two shards generating the same region cannot leave a mixed one.
"""

from __future__ import annotations

import json
import shutil
import time
import uuid
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame
from uavloc.io_atomic import write_json_atomic

from .grid import Grid
from .layout import water
from .meshes import BuildingMeshes, MeshConfig, build_meshes
from .ortho import OrthoConfig, build_ortho, make_context
from .plan import Polyline, Runway, WorldPlan, plan_region
from .regions import RegionSpec, region_spec
from .surface import TreeDensity, building_bases, dsm, place_trees
from .terrain import terrain
from .trees import TreeField

WORLD_FORMAT = "uavloc.synth_world"
WORLD_FORMAT_VERSION = 1


@dataclass(frozen=True)
class WorldConfig:
    """Everything a user may change about how a region is built (the spec says what it looks like)."""

    dsm_res_m: float = 2.0
    size_m: tuple[float, float] | None = None  # None: the spec's size
    origin_deg: tuple[float, float, float] | None = None  # (lat0_deg, lon0_deg, h0); None: the spec's anchor
    ortho: OrthoConfig = field(default_factory=OrthoConfig)
    trees: TreeDensity = field(default_factory=TreeDensity)
    mesh: MeshConfig = field(default_factory=MeshConfig)
    tree_cell_m: float = 5.5

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))


@dataclass
class Region:
    name: str
    seed: int
    spec: RegionSpec
    plan: WorldPlan
    frame: LocalFrame
    dsm_grid: Grid
    ortho_grid: Grid
    ground: np.ndarray
    dsm: np.ndarray
    ortho: np.ndarray
    emission: np.ndarray
    meshes: BuildingMeshes | None
    config: WorldConfig
    timings: dict[str, float]
    tree_count: int = 0

    def geomap(self, night: bool = False):
        """The `uavloc.map.GeoMap` of the region (``night``: emission textures instead of daylight)."""
        from uavloc.map import GeoMap, TexturedMesh

        meshes = []
        if self.meshes is not None:
            tex = self.meshes.texture_night if night else self.meshes.texture_day
            meshes.append(
                TexturedMesh(self.meshes.vertices, self.meshes.faces, self.meshes.uv, tex, 0, "buildings")
            )
        g = self.dsm_grid
        return GeoMap.from_arrays(
            self.frame,
            self.dsm,
            g.x0,
            g.y0,
            g.res,
            self.emission if night else self.ortho,
            meshes,
            name=f"{self.name}{' (night)' if night else ''}",
        )

    def world_info(self) -> dict[str, Any]:
        """The JSON written next to the maps."""
        p = self.plan
        return {
            "format": WORLD_FORMAT,
            "format_version": WORLD_FORMAT_VERSION,
            "region": self.name,
            "seed": self.seed,
            "spec": json.loads(json.dumps(asdict(self.spec))),
            "config": self.config.to_dict(),
            "origin": self.frame.to_dict(),
            "extent_m": [p.extent.x_min, p.extent.y_min, p.extent.x_max, p.extent.y_max],
            "roads": [
                {"kind": r.kind, "width_m": round(r.width, 3), "xy": np.round(r.xy, 3).tolist()}
                for r in p.roads
            ],
            "runway": None
            if p.runway is None
            else {
                "x_thr": p.runway.x_thr,
                "y_thr": p.runway.y_thr,
                "heading_rad": p.runway.heading,
                "length_m": p.runway.length,
                "width_m": p.runway.width,
                "elevation_m": p.runway.elevation,
                "designation": p.runway.designation,
            },
            "counts": {
                "buildings": len(p.buildings),
                "towns": len(p.towns),
                "rivers": len(p.rivers),
                "roads": len(p.roads),
                "trees": int(self.tree_count),
            },
        }


def generate_region(name: str | RegionSpec, seed: int = 0, config: WorldConfig = WorldConfig()) -> Region:
    """Build one region (deterministic in (name, seed, config))."""
    spec = region_spec(name) if isinstance(name, str) else name
    if config.size_m is not None:
        spec = spec.with_size(config.size_m)
    if config.origin_deg is not None:
        lat, lon, h0 = config.origin_deg
        spec = replace(spec, lat0_deg=float(lat), lon0_deg=float(lon), h0=float(h0))
    timings: dict[str, float] = {}
    t = time.perf_counter()
    plan = plan_region(spec, seed)
    e = plan.extent
    g = Grid.covering(e.x_min, e.y_min, e.x_max, e.y_max, config.dsm_res_m)
    timings["plan"] = time.perf_counter() - t

    t = time.perf_counter()
    wf = water(plan, g)
    ground = terrain(plan, g, wf)
    trees = TreeField(np.random.SeedSequence([int(seed), 3, len(spec.name)]), e, cell_m=config.tree_cell_m)
    place_trees(plan, trees, g, wf, config.trees)
    bases = building_bases(plan, ground, g)
    surface = dsm(plan, ground, trees, bases, g)
    timings["dsm"] = time.perf_counter() - t

    t = time.perf_counter()
    og = Grid.covering(e.x_min, e.y_min, e.x_max, e.y_max, config.ortho.res_m)
    ctx = make_context(plan, trees, ground, g, bases, config.ortho)
    day, night = build_ortho(ctx, og)
    timings["ortho"] = time.perf_counter() - t

    t = time.perf_counter()
    meshes = build_meshes(plan, bases, day, night, og, config.mesh)
    timings["meshes"] = time.perf_counter() - t
    frame = LocalFrame.from_deg(spec.lat0_deg, spec.lon0_deg, spec.h0)
    return Region(
        spec.name,
        int(seed),
        spec,
        plan,
        frame,
        g,
        og,
        ground,
        surface,
        day,
        night,
        meshes,
        config,
        timings,
        trees.count,
    )


def save_region(region: Region, folder: str | Path) -> Path:
    """Write the region folder atomically (temporary sibling, then rename); an existing one is kept."""
    folder = Path(folder)
    if (folder / "world.json").is_file():
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.parent / f".{folder.name}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        region.geomap().save(tmp / "geomap")
        region.geomap(night=True).save(tmp / "night")
        with open(tmp / "ground.npy", "wb") as fh:
            np.save(fh, region.ground.astype(np.float32), allow_pickle=False)
        write_json_atomic(tmp / "world.json", region.world_info())
        try:
            tmp.rename(folder)
        except OSError:
            if not (folder / "world.json").is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


@dataclass
class SavedRegion:
    """A region read back from disk: the two GeoMaps and the vectors from ``world.json``."""

    folder: Path
    info: dict[str, Any]
    day: Any
    night: Any
    ground: np.ndarray

    @property
    def ground_median(self) -> float:
        return float(np.median(self.ground))

    def ground_z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bare-earth height (ENU z) at ENU points, bilinear on the DSM grid (clamped at the edges)."""
        from uavloc.map import bilinear

        r, c = self.day.xy_to_rc(x, y)
        H, W = self.ground.shape
        return bilinear(self.ground, np.clip(r, 0, H - 1), np.clip(c, 0, W - 1))

    @property
    def name(self) -> str:
        return self.info["region"]

    @property
    def frame(self) -> LocalFrame:
        return self.day.frame

    def roads(self, kinds: tuple[str, ...] | None = None) -> list[Polyline]:
        return [
            Polyline(np.asarray(r["xy"], float), float(r["width_m"]), r["kind"])
            for r in self.info["roads"]
            if kinds is None or r["kind"] in kinds
        ]

    def runway(self) -> Runway | None:
        r = self.info.get("runway")
        if r is None:
            return None
        return Runway(r["x_thr"], r["y_thr"], r["heading_rad"], r["length_m"], r["width_m"], r["elevation_m"])


def load_region(folder: str | Path, night: bool = True) -> SavedRegion:
    """Read a region folder written by `save_region` (one-line errors for missing or foreign folders)."""
    from uavloc.map import GeoMap

    folder = Path(folder)
    path = folder / "world.json"
    if not path.is_file():
        raise DataError(f"{folder}: no world.json; generate the region with `python -m datasets.synth world`")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: unreadable JSON ({exc}); delete the folder and generate it again") from None
    if info.get("format") != WORLD_FORMAT or info.get("format_version") != WORLD_FORMAT_VERSION:
        raise DataError(
            f"{path}: format {info.get('format')!r} v{info.get('format_version')}, expected {WORLD_FORMAT!r} "
            f"v{WORLD_FORMAT_VERSION}; regenerate the region"
        )
    day = GeoMap.load(folder / "geomap")
    nightmap = GeoMap.load(folder / "night") if night else None
    ground = np.load(folder / "ground.npy", allow_pickle=False)
    return SavedRegion(folder, info, day, nightmap, ground)
