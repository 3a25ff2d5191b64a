"""Seeded synthetic SegMap segments: procedural objects seen by a virtual range sensor.

Every object (building, box, pole, tree, car, wall, L-shape, sphere, cone, composite; 0.5-12 m)
is a small triangle mesh, sampled densely on its surface once. Each of its views places a
sensor around it, keeps the front-facing samples, and keeps the *nearest* sample in every
angular cell of the sensor (a z-buffer on a spherical grid: occluded surfaces never win a cell),
so a view is a partial, sensor-like scan. Then range noise along the ray, random dropout and
sometimes a plane cut (segmentation error) make duplicates of one object differ. A quarter of
the objects are "siblings": the previous object's shape with every size rescaled by 0.8-1.25,
so different objects can look alike.

Output: the segmappy layout (`uavloc.segments.segmappy_io`): segment_id = object index,
duplicate_id = view index, label = category, position = centroid of the view's points (world
ENU, metres), features = `uavloc.segments.eigen_features`. Object i uses only the random
streams seeded by (seed, i), so a shard holds exactly the objects the unsharded run would.
"""

from __future__ import annotations

import shutil
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from datasets.segmap.augment import random_plane_cut
from uavloc.errors import MissingFileError
from uavloc.io_atomic import atomic_text_file
from uavloc.segments.eigen_features import EIGEN_FEATURE_NAMES, eigen_features
from uavloc.segments.segmappy_io import (
    FEATURES_FILE,
    LABELS_FILE,
    MATCHES_FILE,
    POSITIONS_FILE,
    SEGMENTS_FILE,
    SegmentSet,
    make_manifest,
    read_manifest,
    write_manifest,
    write_segment_set,
)

CLASS_NAMES = ("building", "box", "pole", "tree", "car", "wall", "l_shape", "sphere", "cone", "composite")
GENERATOR_NAME = "datasets.segmap.synth"


@dataclass(frozen=True)
class SynthConfig:
    """Generator settings; all of them go into the manifest."""

    n_objects: int = 400
    views: int = 6
    seed: int = 0
    points_min: int = 200  # target points per view, log-uniform in [points_min, points_max]
    points_max: int = 2000
    dense_samples: int = 24000  # surface samples per object, shared by its views
    range_noise_m: tuple[float, float] = (0.005, 0.03)
    dropout_max: float = 0.15
    cut_probability: float = 0.3
    cut_frac: tuple[float, float] = (0.1, 0.4)
    sibling_probability: float = 0.25
    world_half_extent_m: float = 500.0
    min_points: int = 30


# --------------------------------------------------------------------------- mesh primitives
# A primitive is (triangles [T, 3, 3], centre [3], fuzz_m): triangles are oriented outwards
# from the centre (every primitive is convex or star-shaped about it); fuzz displaces samples
# along the normal (tree crowns).


def _quads(quads: np.ndarray) -> np.ndarray:
    """[Q, 4, 3] quads -> [2Q, 3, 3] triangles."""
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _box(sx: float, sy: float, sz: float, z0: float = 0.0, top: bool = True, bottom: bool = False):
    x, y = sx / 2, sy / 2
    c = np.array([[-x, -y], [x, -y], [x, y], [-x, y]])
    lo = np.c_[c, np.full(4, z0)]
    hi = np.c_[c, np.full(4, z0 + sz)]
    faces = [np.stack([lo[k], lo[(k + 1) % 4], hi[(k + 1) % 4], hi[k]]) for k in range(4)]
    if top:
        faces.append(hi)
    if bottom:
        faces.append(lo)
    return _quads(np.stack(faces)), np.array([0.0, 0.0, z0 + sz / 2]), 0.0


def _cylinder(r: float, h: float, z0: float = 0.0, n: int = 20, top: bool = True):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[r * np.cos(t), r * np.sin(t)]
    lo = np.c_[ring, np.full(n, z0)]
    hi = np.c_[ring, np.full(n, z0 + h)]
    k1 = np.roll(np.arange(n), -1)
    tris = [_quads(np.stack([lo, lo[k1], hi[k1], hi], axis=1))]
    if top:
        centre = np.broadcast_to([0.0, 0.0, z0 + h], (n, 3))
        tris.append(np.stack([centre, hi, hi[k1]], axis=1))
    return np.concatenate(tris), np.array([0.0, 0.0, z0 + h / 2]), 0.0


def _cone(r: float, h: float, z0: float = 0.0, n: int = 20, bottom: bool = False):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[r * np.cos(t), r * np.sin(t), np.full(n, z0)]
    k1 = np.roll(np.arange(n), -1)
    apex = np.broadcast_to([0.0, 0.0, z0 + h], (n, 3))
    tris = [np.stack([ring, ring[k1], apex], axis=1)]
    if bottom:
        tris.append(np.stack([np.broadcast_to([0.0, 0.0, z0], (n, 3)), ring[k1], ring], axis=1))
    return np.concatenate(tris), np.array([0.0, 0.0, z0 + h / 3]), 0.0


def _ellipsoid(
    radii, centre, bumps: np.ndarray | None = None, n_lat: int = 10, n_lon: int = 20, fuzz: float = 0.0
):
    """Ellipsoid mesh; ``bumps`` [K, 5] = (wx, wy, wz, phase, amplitude) modulate the radius smoothly."""
    th = np.linspace(0, np.pi, n_lat + 1)
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    th, ph = np.meshgrid(th, ph, indexing="ij")
    u = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    scale = np.ones(th.shape)
    if bumps is not None:
        for wx, wy, wz, phase, amp in bumps:
            scale = scale + amp * np.sin(u @ np.array([wx, wy, wz]) + phase)
    v = u * np.asarray(radii) * scale[..., None] + np.asarray(centre)
    j1 = np.roll(np.arange(n_lon), -1)
    quads = np.stack([v[:-1], v[:-1][:, j1], v[1:][:, j1], v[1:]], axis=2).reshape(-1, 4, 3)
    return _quads(quads), np.asarray(centre, dtype=np.float64), fuzz


def _gable_roof(sx: float, sy: float, hr: float, z0: float):
    x, y = sx / 2, sy / 2
    a, b, c, d = [-x, -y, z0], [x, -y, z0], [x, y, z0], [-x, y, z0]
    r0, r1 = [-x, 0, z0 + hr], [x, 0, z0 + hr]
    slopes = _quads(np.array([[a, b, r1, r0], [c, d, r0, r1]], dtype=np.float64))
    gables = np.array([[a, d, r0], [b, c, r1]], dtype=np.float64)
    return np.concatenate([slopes, gables]), np.array([0.0, 0.0, z0 + hr / 3]), 0.0


def _moved(prim, rotation: np.ndarray | None = None, shift=(0.0, 0.0, 0.0)):
    """Rigidly move a primitive (rotation about the origin, then shift)."""
    tris, centre, fuzz = prim
    rotation = np.eye(3) if rotation is None else rotation
    shift = np.asarray(shift, dtype=np.float64)
    return tris @ rotation.T + shift, rotation @ centre + shift, fuzz


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_ROT_X90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z axis -> -y


# --------------------------------------------------------------------------- object shapes
# Parameters are a flat dict: floats are sizes in metres (rescaled for siblings), ints are choices.


def _sample_params(category: int, rng: np.random.Generator) -> dict[str, float | int]:
    u = rng.uniform
    name = CLASS_NAMES[category]
    if name == "building":
        return {"w": u(4, 10), "l": u(4, 12), "h": u(3, 10), "roof": int(rng.integers(2)), "hr": u(1, 3)}
    if name == "box":
        return {"sx": u(0.5, 2.5), "sy": u(0.5, 2.5), "sz": u(0.5, 2.5)}
    if name == "pole":
        return {
            "r": u(0.05, 0.25),
            "h": u(2, 8),
            "top": int(rng.integers(3)),
            "a": u(0.6, 2.0),
            "b": u(0.4, 0.9),
        }
    if name == "tree":
        return {
            "tr": u(0.1, 0.35), "th": u(1, 3.5), "conifer": int(rng.random() < 0.4),
            "cr": u(1, 3.5), "cz": u(0.8, 1.3), "ch": u(3, 8),
        }  # fmt: skip
    if name == "car":
        return {"l": u(3.6, 5), "w": u(1.6, 2.0), "h": u(0.6, 0.9), "cl": u(0.45, 0.6), "ch": u(0.45, 0.65)}
    if name == "wall":
        return {"l": u(3, 12), "t": u(0.15, 0.5), "h": u(1, 4)}
    if name == "l_shape":
        return {"l1": u(2, 8), "l2": u(2, 8), "t": u(0.2, 3.0), "h": u(1, 5)}
    if name == "sphere":
        return {"r": u(0.3, 2.0), "lift": u(0, 2) if rng.random() < 0.3 else 0.0}
    if name == "cone":
        return {"r": u(0.3, 2.0), "h": u(0.5, 4)}
    return {  # composite
        "kind": int(rng.integers(5)), "a": u(1, 4), "b": u(1, 4), "c": u(1, 5), "d": u(0.2, 1.5),
    }  # fmt: skip


def _primitives(category: int, p: dict[str, Any], bumps: np.ndarray) -> list:
    name = CLASS_NAMES[category]
    if name == "building":
        if p["roof"]:
            long, short = max(p["w"], p["l"]), min(p["w"], p["l"])
            return [_box(long, short, p["h"], top=False), _gable_roof(long, short, p["hr"], p["h"])]
        return [_box(p["w"], p["l"], p["h"])]
    if name == "box":
        return [_box(p["sx"], p["sy"], p["sz"])]
    if name == "pole":
        prims = [_cylinder(p["r"], p["h"])]
        if p["top"] == 1:  # lamp arm
            arm = _box(p["a"], 0.12, 0.12, z0=p["h"] - 0.3)
            prims.append(_moved(arm, shift=(p["a"] / 2, 0, 0)))
        elif p["top"] == 2:  # sign plate
            prims.append(_box(0.05, p["a"], p["b"], z0=p["h"] - p["b"] - 0.2))
        return prims
    if name == "tree":
        trunk = _cylinder(p["tr"], p["th"], top=False)
        if p["conifer"]:
            crown = _cone(p["cr"], p["ch"], z0=p["th"] * 0.6, bottom=True)
            crown = (crown[0], crown[1], 0.06 * p["cr"])
        else:
            rz = p["cr"] * p["cz"]
            crown = _ellipsoid((p["cr"], p["cr"], rz), (0, 0, p["th"] + 0.8 * rz), bumps, fuzz=0.06 * p["cr"])
        return [trunk, crown]
    if name == "car":
        body = _box(p["l"], p["w"], p["h"], z0=0.3)
        cabin = _box(p["l"] * p["cl"], p["w"] * 0.88, p["ch"], z0=0.3 + p["h"])
        prims = [body, _moved(cabin, shift=(-0.08 * p["l"], 0, 0))]
        for sx in (-0.32, 0.32):
            for sy in (-1, 1):
                wheel = _moved(_cylinder(0.32, 0.2, z0=-0.1), _ROT_X90)
                prims.append(_moved(wheel, shift=(sx * p["l"], sy * p["w"] / 2, 0.32)))
        return prims
    if name == "wall":
        return [_box(p["l"], p["t"], p["h"])]
    if name == "l_shape":
        a = _moved(_box(p["l1"], p["t"], p["h"]), shift=(p["l1"] / 2, p["t"] / 2, 0))
        b = _moved(_box(p["t"], p["l2"], p["h"]), shift=(p["t"] / 2, p["t"] + p["l2"] / 2, 0))
        return [a, b]
    if name == "sphere":
        return [_ellipsoid((p["r"],) * 3, (0, 0, p["r"] + p["lift"]))]
    if name == "cone":
        return [_cone(p["r"], p["h"])]
    a, b, c, d = p["a"], p["b"], p["c"], p["d"]
    kind = p["kind"]
    if kind == 0:  # block with a tank on the roof
        return [_box(a, b, c), _cylinder(d, d * 1.5, z0=c)]
    if kind == 1:  # bollard / water tower: post with a ball
        return [_cylinder(d * 0.3, c), _ellipsoid((d,) * 3, (0, 0, c + d * 0.9))]
    if kind == 2:  # tower with a spire
        return [_box(a, a, c), _cone(a * 0.6, b, z0=c)]
    if kind == 3:  # tiered block
        return [_box(a, b, c * 0.6), _box(a * 0.6, b * 0.6, c * 0.5, z0=c * 0.6)]
    return [_cylinder(a * 0.5, c), _cylinder(d * 0.1, b + c, z0=0)]  # tank with a mast


def object_params(config: SynthConfig, index: int) -> dict[str, Any]:
    """Category, shape parameters and placement of object ``index`` (depends on (seed, index) only)."""
    rng = np.random.default_rng([config.seed, index, 0])
    category = int(rng.integers(len(CLASS_NAMES)))
    params = _sample_params(category, rng)
    bumps = np.c_[rng.normal(scale=2.0, size=(4, 3)), rng.uniform(0, 2 * np.pi, 4), rng.uniform(0.03, 0.1, 4)]
    out: dict[str, Any] = {"category": category, "params": params, "bumps": bumps, "sibling_of": -1}
    # a sibling copies the previous object's base shape (not its placement) at another scale
    sib = np.random.default_rng([config.seed, index, 2])
    if index > 0 and sib.random() < config.sibling_probability:
        base = object_params(replace(config, sibling_probability=0.0), index - 1)
        scale = sib.uniform(0.8, 1.25, size=len(base["params"]))
        params = {
            k: (v * s if isinstance(v, float) else v) for (k, v), s in zip(base["params"].items(), scale)
        }
        out.update(category=base["category"], params=params, bumps=base["bumps"], sibling_of=index - 1)
    place = np.random.default_rng([config.seed, index, 1])
    h = config.world_half_extent_m
    out["yaw"] = float(place.uniform(0, 2 * np.pi))
    out["origin"] = np.array([place.uniform(-h, h), place.uniform(-h, h), 0.0])
    return out


def object_mesh(config: SynthConfig, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """(triangles [T, 3, 3] world, outward unit normals [T, 3], fuzz [T], category, sibling_of)."""
    obj = object_params(config, index)
    prims = _primitives(obj["category"], obj["params"], obj["bumps"])
    rotation = _rot_z(obj["yaw"])
    tris, normals, fuzz = [], [], []
    for t, centre, f in prims:  # a handful of primitives per object
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        inward = np.einsum("ij,ij->i", n, t.mean(axis=1) - centre) < 0
        t = np.where(inward[:, None, None], t[:, [0, 2, 1]], t)
        n = np.where(inward[:, None], -n, n)
        tris.append(t @ rotation.T + obj["origin"])
        normals.append(n @ rotation.T)
        fuzz.append(np.full(len(t), f))
    return (
        np.concatenate(tris),
        np.concatenate(normals),
        np.concatenate(fuzz),
        obj["category"],
        obj["sibling_of"],
    )


def sample_surface(
    tris: np.ndarray, normals: np.ndarray, fuzz: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted uniform surface samples (points [n, 3], unit normals [n, 3])."""
    area = 0.5 * np.linalg.norm(normals, axis=1)
    pick = np.searchsorted(np.cumsum(area), rng.random(n) * area.sum(), side="right")
    pick = np.minimum(pick, len(tris) - 1)
    r1, r2 = np.sqrt(rng.random(n)), rng.random(n)
    t = tris[pick]
    pts = (1 - r1)[:, None] * t[:, 0] + (r1 * (1 - r2))[:, None] * t[:, 1] + (r1 * r2)[:, None] * t[:, 2]
    unit = normals[pick] / np.maximum(np.linalg.norm(normals[pick], axis=1, keepdims=True), 1e-12)
    pts += unit * (rng.normal(size=n) * fuzz[pick])[:, None]
    return pts, unit


# --------------------------------------------------------------------------- virtual sensor


def observe(
    points: np.ndarray,
    normals: np.ndarray,
    sensor: np.ndarray,
    n_target: int,
    noise_m: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """One scan of dense surface samples from ``sensor``: nearest sample per angular cell + range noise.

    The cell size is chosen so the object yields about ``n_target`` cells but never fewer than
    three front-facing samples per cell on average; a winner farther than ``4 cell`` (relative)
    behind the nearest sample of its 2x2-cell neighbourhood is dropped, so hidden surfaces do
    not leak through cells that the front surface happens to leave empty.
    """
    ray = points - sensor
    front = np.einsum("ij,ij->i", ray, normals) < 0
    ray = ray[front]
    if len(ray) < 3:
        return np.zeros((0, 3))
    fwd = ray.mean(axis=0)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.cross(right, fwd)
    x, y, z = ray @ right, ray @ up, ray @ fwd
    az, el = np.arctan2(x, z), np.arctan2(y, np.hypot(x, z))
    area = max((np.ptp(az) * np.ptp(el)) * 0.6, 1e-12)
    cell = max(np.sqrt(area / n_target), np.sqrt(3.0 * area / len(ray)))
    ia = np.floor((az - az.min()) / cell).astype(np.int64)
    ie = np.floor((el - el.min()) / cell).astype(np.int64)
    key = ia * (ie.max() + 1) + ie
    rng_m = np.linalg.norm(ray, axis=1)
    order = np.lexsort((rng_m, key))
    first = order[np.r_[True, key[order][1:] != key[order][:-1]]]
    # a fine cell with no front sample would let a hidden one win: check against a 2x coarser
    # z-buffer (many samples per cell) and drop winners far behind its nearest surface
    coarse = (ia // 2) * (ie.max() // 2 + 1) + ie // 2
    zmin = np.full(coarse.max() + 1, np.inf)
    np.minimum.at(zmin, coarse, rng_m)
    first = first[rng_m[first] <= zmin[coarse[first]] * (1.0 + 4.0 * cell)]
    direction = ray[first] / rng_m[first, None]
    return sensor + direction * (rng_m[first] + rng.normal(scale=noise_m, size=len(first)))[:, None]


def _sensor_position(tris: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    verts = tris.reshape(-1, 3)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    az, el = rng.uniform(0, 2 * np.pi), np.deg2rad(rng.uniform(-5, 50))
    dist = radius * rng.uniform(1.3, 3.0) + rng.uniform(1.0, 15.0)
    sensor = centre + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    sensor[2] = max(sensor[2], 0.5)
    return sensor


def generate_object(config: SynthConfig, index: int) -> tuple[list[np.ndarray], int, int]:
    """Views of object ``index``: (list of [n_v, 3] world points, category, sibling_of)."""
    tris, normals, fuzz, category, sibling_of = object_mesh(config, index)
    rng = np.random.default_rng([config.seed, index, 3])
    dense, dense_n = sample_surface(tris, normals, fuzz, config.dense_samples, rng)
    views = []
    for _ in range(config.views):  # a few views per object; each is vectorised over its points
        for _attempt in range(5):
            sensor = _sensor_position(tris, rng)
            n_target = int(np.exp(rng.uniform(np.log(config.points_min), np.log(config.points_max))))
            pts = observe(dense, dense_n, sensor, n_target, rng.uniform(*config.range_noise_m), rng)
            pts = pts[rng.random(len(pts)) >= rng.uniform(0, config.dropout_max)]
            if len(pts) and rng.random() < config.cut_probability:
                keep = random_plane_cut(
                    pts, np.zeros(len(pts), np.int64), rng, *config.cut_frac, n_segments=1
                )
                pts = pts[keep]
            if len(pts) >= config.min_points:
                break
        views.append(pts)
    return views, category, sibling_of


# --------------------------------------------------------------------------- sets, shards, merge


def parse_shard(text: str | None) -> tuple[int, int]:
    """'i/n' -> (i, n) with 0 <= i < n; None -> (0, 1)."""
    if text is None:
        return 0, 1
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard {text!r} is not 'i/n'; fix: e.g. --shard 0/4") from None
    if not 0 <= i < n:
        raise ValueError(f"--shard {text!r}: need 0 <= i < n; fix: e.g. --shard 3/4 is the last of four")
    return i, n


def generate_segment_set(config: SynthConfig, shard: tuple[int, int] = (0, 1)) -> SegmentSet:
    """Objects shard[0], shard[0]+shard[1], ... of ``config`` as a `SegmentSet` with its manifest."""
    i, n = shard
    views, sids, dids, labels, siblings = [], [], [], [], []
    for index in range(i, config.n_objects, n):
        obj_views, category, sibling_of = generate_object(config, index)
        kept = [v for v in obj_views if len(v)]
        views += kept
        sids += [index] * len(kept)
        dids += [d for d, v in enumerate(obj_views) if len(v)]
        labels.append((index, category))
        if sibling_of >= 0:
            siblings.append([index, sibling_of])
    seg = SegmentSet.from_list(views, np.array(sids, np.int64), np.array(dids, np.int64))
    seg.label_ids = np.array([a for a, _ in labels], dtype=np.int64)
    seg.labels = np.array([b for _, b in labels], dtype=np.int64)
    index = seg.seg_index()
    sums = np.stack(
        [np.bincount(index, weights=seg.points[:, a], minlength=seg.n_segments) for a in range(3)], 1
    )
    seg.positions = sums / np.maximum(seg.counts, 1)[:, None]
    seg.features = eigen_features(seg.points, index, seg.n_segments)
    seg.feature_names = list(EIGEN_FEATURE_NAMES)
    seg.manifest = make_manifest(
        frame="world_enu",
        class_names=list(CLASS_NAMES),
        generator={"name": GENERATOR_NAME, "kind": "segments", **_jsonable(asdict(config))},
        positions="centroid of the observed points",
        siblings=siblings,
        **({"shard": {"index": i, "count": n}} if n > 1 else {}),
    )
    return seg


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def shard_dir(out: str | Path, shard: tuple[int, int]) -> Path:
    """Where shard (i, n) is written: ``out`` itself when n == 1, else ``out/shard_i_of_n``."""
    i, n = shard
    return Path(out) if n == 1 else Path(out) / f"shard_{i}_of_{n}"


def write_synth_segments(out: str | Path, config: SynthConfig, shard: tuple[int, int] = (0, 1)) -> Path:
    """Generate and write one shard; a finished shard with the same settings is left as it is."""
    folder = shard_dir(out, shard)
    done = read_manifest(folder) if (folder / "manifest.json").is_file() else None
    if done is not None and done.get("generator") == {
        "name": GENERATOR_NAME,
        "kind": "segments",
        **_jsonable(asdict(config)),
    }:
        return folder
    seg = generate_segment_set(config, shard)
    return write_segment_set(folder, seg)


_MERGED_FILES = (SEGMENTS_FILE, LABELS_FILE, POSITIONS_FILE, FEATURES_FILE, MATCHES_FILE)


def merge_segment_shards(dirs: list[str | Path], out: str | Path) -> Path:
    """Merge finished shards by their manifests: check they are one complete run, then concatenate files.

    Files are copied byte for byte (no parsing); objects are disjoint across shards, so segment
    ids cannot collide. The merged folder holds the objects shard by shard.
    """
    dirs = [Path(d) for d in dirs]
    manifests = []
    for d in dirs:
        m = read_manifest(d) if d.is_dir() else None
        if m is None:
            raise MissingFileError(f"{d}: no manifest.json; fix: pass finished shard folders (shard_i_of_n)")
        manifests.append(m)
    first = manifests[0]
    for d, m in zip(dirs, manifests):
        for key in ("generator", "class_names", "feature_names", "frame", "format_version"):
            if m.get(key) != first.get(key):
                raise ValueError(f"{d}: {key} differs from {dirs[0]}; fix: merge shards of one run only")
    count = first.get("shard", {}).get("count", 1)
    indices = sorted(m.get("shard", {}).get("index", 0) for m in manifests)
    if any(m.get("shard", {}).get("count", 1) != count for m in manifests) or indices != list(range(count)):
        missing = sorted(set(range(count)) - set(indices))
        raise ValueError(
            f"shards {indices} of {count} given (missing {missing}, or repeated); fix: pass each shard_i_of_{count} once"
        )
    order = np.argsort([m.get("shard", {}).get("index", 0) for m in manifests])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name in _MERGED_FILES:
        parts = [dirs[k] / name for k in order if (dirs[k] / name).is_file()]
        if not parts:
            continue
        with atomic_text_file(out / name) as dst:
            for part in parts:
                with open(part, encoding="utf-8") as src:
                    shutil.copyfileobj(src, dst, length=1 << 20)
    merged = {k: v for k, v in first.items() if k not in ("shard", "counts", "siblings")}
    merged["counts"] = {
        key: int(sum(m.get("counts", {}).get(key, 0) for m in manifests))
        for key in ("segments", "points", "segment_ids")
    }
    merged["siblings"] = sorted(s for m in manifests for s in m.get("siblings", []))
    merged["merged_from"] = [str(dirs[k]) for k in order]
    write_manifest(out, merged)
    return out
