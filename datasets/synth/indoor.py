"""Synthetic RGB-D indoor rooms for Mask R-CNN-lite and segment extraction (papers/002 sections 3.1-3.3).

Each room is a ``room_size_m`` square hall (the thesis's 10 m x 10 m ASTA arena) with walls and
pillars (class Building), cardboard boxes (Box), tables (Table) with monitors/laptops (Computer),
chairs (Chair), walking people (People, dynamic meshes moved every frame) and clutter such as bins,
cones and crates (Other): the thesis's seven classes. Meshes are flat-shaded (per-face Lambert
baked into vertex colours) and drawn with the project's renderer (`uavloc.render`, moderngl on
EGL); the renderer's instance-id image gives exact masks.

A drone-like camera (RealSense D455-like, 640x480) flies smooth, motion-capture-like trajectories
inside every room: a *mapping* flight sampled at ``mapping_hz`` (5 Hz) and a *testing* flight at
``testing_hz`` (30 Hz). Each flight is written in the RGB-D sequence layout of
`uavloc.instseg.rgbd_io` (RGB PNG, uint16 mm depth PNG, intrinsics JSON, poses CSV with T_wc) plus
a COCO file with compressed-RLE masks; the root gets one merged ``annotations.json`` (image entries
carry their ``sequence`` = room, so a split never separates a room's frames) and a manifest.
Generation is seeded, deterministic and resumable per flight (a flight with its ``done.json`` is
skipped), and shards by room (``shard=(i, n)``).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from uavloc.geometry.camera import PinholeCamera
from uavloc.instseg.rgbd_io import Intrinsics, write_depth_png, write_intrinsics, write_poses, write_rgb
from uavloc.io_atomic import write_json_atomic
from uavloc.map.mesh import TexturedMesh

CLASSES = ["Box", "Building", "Computer", "Table", "Chair", "People", "Other"]
FORMAT = "uavloc-indoor-rgbd"
FORMAT_VERSION = 1
_LIGHT = np.array([0.35, 0.5, 0.8]) / np.linalg.norm([0.35, 0.5, 0.8])


@dataclass(frozen=True)
class IndoorConfig:
    """What `write_indoor_dataset` generates (metres, seconds, Hz)."""

    rooms: int = 12
    seed: int = 0
    width: int = 640
    height: int = 480
    fx: float = 386.0
    fy: float = 386.0
    room_size_m: float = 10.0
    room_height_m: float = 4.0
    mapping_seconds: float = 12.0
    mapping_hz: float = 5.0
    testing_seconds: float = 0.0
    testing_hz: float = 30.0
    boxes: tuple[int, int] = (4, 9)
    tables: tuple[int, int] = (2, 4)
    chairs: tuple[int, int] = (2, 6)
    people: tuple[int, int] = (1, 3)
    clutter: tuple[int, int] = (2, 6)
    pillars: tuple[int, int] = (0, 3)
    min_mask_pixels: int = 80
    depth_noise_per_m2: float = 0.002  # sigma = k * z^2 m, a structured-light-like error
    max_depth_m: float = 20.0

    def __post_init__(self) -> None:
        for name in ("boxes", "tables", "chairs", "people", "clutter", "pillars"):
            object.__setattr__(self, name, tuple(int(v) for v in getattr(self, name)))

    @property
    def camera(self) -> PinholeCamera:
        return PinholeCamera(
            self.width, self.height, self.fx, self.fy, (self.width - 1) / 2, (self.height - 1) / 2
        )


# --------------------------------------------------------------------------- mesh primitives


def _shade(normals: np.ndarray, colour: np.ndarray) -> np.ndarray:
    light = 0.45 + 0.55 * np.clip(normals @ _LIGHT, 0.0, 1.0) + 0.1 * np.abs(normals[:, 2])
    return np.clip(colour[None] * light[:, None], 0, 255)


def _box(centre, size, yaw: float, colour) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Axis box rotated by ``yaw`` about z: flat-shaded (24 vertices, 12 faces)."""
    c, (sx, sy, sz) = np.asarray(centre, float), size
    faces_n = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    verts, cols, tris = [], [], []
    for k, n in enumerate(faces_n):
        a = np.roll(n, 1)
        b = np.cross(n, a)
        quad = np.array([n + a + b, n - a + b, n - a - b, n + a - b]) * 0.5 * np.array([sx, sy, sz])
        verts.append(quad)
        cols.append(np.repeat(n[None], 4, 0))
        tris += [[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]]
    v = np.concatenate(verts)
    n = np.concatenate(cols)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    return v @ R.T + c, np.array(tris), _shade(n @ R.T, np.asarray(colour, float))


def _cylinder(centre, radius: float, height: float, colour, segments: int = 12):
    """Closed prism about z (flat-shaded sides, caps)."""
    c = np.asarray(centre, float)
    ang = np.linspace(0, 2 * np.pi, segments + 1)
    verts, norms, tris = [], [], []
    for i in range(segments):
        a0, a1 = ang[i], ang[i + 1]
        p0 = np.array([np.cos(a0), np.sin(a0), 0]) * radius
        p1 = np.array([np.cos(a1), np.sin(a1), 0]) * radius
        h = np.array([0, 0, height / 2])
        base = len(verts)
        verts += [p0 - h, p1 - h, p1 + h, p0 + h]
        nm = np.array([np.cos((a0 + a1) / 2), np.sin((a0 + a1) / 2), 0])
        norms += [nm] * 4
        tris += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
        for z, nz in ((height / 2, 1.0), (-height / 2, -1.0)):
            base = len(verts)
            verts += [np.array([0, 0, z]), p0 + [0, 0, z], p1 + [0, 0, z]]
            norms += [np.array([0, 0, nz])] * 3
            tris.append([base, base + 1, base + 2])
    return np.array(verts) + c, np.array(tris), _shade(np.array(norms), np.asarray(colour, float))


def _cone(centre, radius: float, height: float, colour, segments: int = 12):
    c = np.asarray(centre, float)
    ang = np.linspace(0, 2 * np.pi, segments + 1)
    verts, norms, tris = [], [], []
    for i in range(segments):
        p0 = np.array([np.cos(ang[i]), np.sin(ang[i]), 0]) * radius
        p1 = np.array([np.cos(ang[i + 1]), np.sin(ang[i + 1]), 0]) * radius
        top = np.array([0, 0, height])
        n = np.cross(p1 - p0, top - p0)
        n /= np.linalg.norm(n)
        base = len(verts)
        verts += [p0, p1, top]
        norms += [n] * 3
        tris.append([base, base + 1, base + 2])
    return np.array(verts) + c, np.array(tris), _shade(np.array(norms), np.asarray(colour, float))


def _merge(parts, instance_id: int, name: str) -> TexturedMesh:
    verts, faces, cols, off = [], [], [], 0
    for v, f, c in parts:
        verts.append(v)
        faces.append(f + off)
        cols.append(c)
        off += len(v)
    return TexturedMesh(
        np.concatenate(verts),
        np.concatenate(faces).astype(np.int64),
        instance_id=instance_id,
        name=name,
        vertex_colors=np.clip(np.rint(np.concatenate(cols)), 0, 255).astype(np.uint8),
    )


def _jitter(rng: np.random.Generator, base, amount: float = 25.0) -> np.ndarray:
    return np.clip(np.asarray(base, float) + rng.normal(0, amount, 3), 0, 255)


# --------------------------------------------------------------------------- objects


def _table(rng, x, y, yaw, with_computer: bool):
    w, d, h = rng.uniform(1.0, 1.8), rng.uniform(0.6, 0.9), rng.uniform(0.7, 0.78)
    top = _jitter(rng, rng.choice([[200, 170, 120], [230, 230, 225], [90, 70, 55]]), 15)
    legs = _jitter(rng, [60, 60, 65], 10)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    parts = [_box([x, y, h - 0.02], (w, d, 0.04), yaw, top)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = R @ [sx * (w / 2 - 0.05), sy * (d / 2 - 0.05)]
            parts.append(_box([x + lx, y + ly, (h - 0.04) / 2], (0.05, 0.05, h - 0.04), yaw, legs))
    computer = None
    if with_computer:
        cx, cy = R @ [rng.uniform(-w / 4, w / 4), rng.uniform(-0.05, 0.15) * d]
        body = _jitter(rng, [35, 35, 40], 8)
        if rng.random() < 0.6:  # monitor on a stand
            mw, mh = rng.uniform(0.45, 0.65), rng.uniform(0.3, 0.4)
            screen = _box([x + cx, y + cy, h + 0.12 + mh / 2], (mw, 0.04, mh), yaw, body)
            stand = _box([x + cx, y + cy, h + 0.06], (0.06, 0.06, 0.12), yaw, body)
            foot = _box([x + cx, y + cy, h + 0.01], (0.2, 0.15, 0.02), yaw, body)
            computer = [screen, stand, foot]
        else:  # open laptop
            lw = rng.uniform(0.3, 0.38)
            base = _box(
                [x + cx, y + cy, h + 0.012], (lw, 0.24, 0.024), yaw, _jitter(rng, [170, 170, 175], 10)
            )
            lid = _box([x + cx, y + cy + 0.0, h + 0.13], (lw, 0.015, 0.22), yaw, body)
            computer = [base, lid]
    return parts, computer, (w, d)


def _chair(rng, x, y, yaw):
    s, h = rng.uniform(0.42, 0.5), rng.uniform(0.42, 0.48)
    col = _jitter(rng, rng.choice([[30, 60, 140], [150, 30, 30], [40, 40, 40], [40, 120, 60]]), 15)
    metal = _jitter(rng, [120, 120, 125], 10)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    parts = [_box([x, y, h], (s, s, 0.05), yaw, col)]
    bx, by = R @ [0, -s / 2 + 0.03]
    parts.append(_box([x + bx, y + by, h + 0.25], (s, 0.05, 0.45), yaw, col))
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = R @ [sx * (s / 2 - 0.03), sy * (s / 2 - 0.03)]
            parts.append(_box([x + lx, y + ly, h / 2], (0.035, 0.035, h), yaw, metal))
    return parts


def _person(rng):
    """A person in its own frame (feet at the origin, facing +x); drawn as a dynamic mesh."""
    height = rng.uniform(1.6, 1.9)
    shirt = _jitter(rng, rng.choice([[200, 40, 40], [40, 80, 170], [230, 230, 230], [60, 140, 70]]), 25)
    trousers = _jitter(rng, rng.choice([[40, 40, 60], [90, 70, 50], [30, 30, 30]]), 10)
    skin = _jitter(rng, rng.choice([[230, 190, 160], [190, 140, 100], [120, 85, 60]]), 10)
    leg = 0.47 * height
    torso = 0.3 * height
    parts = [
        _box([0, -0.1, leg / 2], (0.16, 0.15, leg), 0.0, trousers),
        _box([0, 0.1, leg / 2], (0.16, 0.15, leg), 0.0, trousers),
        _box([0, 0, leg + torso / 2], (0.24, 0.42, torso), 0.0, shirt),
        _box([0, -0.27, leg + torso * 0.55], (0.1, 0.1, torso * 0.95), 0.0, shirt),
        _box([0, 0.27, leg + torso * 0.55], (0.1, 0.1, torso * 0.95), 0.0, shirt),
        _cylinder([0, 0, leg + torso + 0.03], 0.06, 0.06, skin, 8),
        _box([0, 0, leg + torso + 0.15], (0.2, 0.18, 0.22), 0.0, skin),
    ]
    return parts


def _clutter(rng, x, y):
    kind = rng.integers(4)
    if kind == 0:  # bin
        return [_cylinder([x, y, 0.3], rng.uniform(0.15, 0.25), 0.6, _jitter(rng, [60, 90, 60], 30))]
    if kind == 1:  # traffic cone
        return [_cone([x, y, 0.0], 0.18, rng.uniform(0.45, 0.7), _jitter(rng, [240, 110, 20], 15))]
    if kind == 2:  # crate / shelf
        w, d, h = rng.uniform(0.6, 1.2), rng.uniform(0.3, 0.5), rng.uniform(0.8, 1.6)
        col = _jitter(rng, [140, 140, 150], 20)
        return [_box([x, y, h / 2], (w, d, h), rng.uniform(0, np.pi), col)]
    return [_cylinder([x, y, 0.45], 0.28, 0.9, _jitter(rng, [30, 70, 160], 30), 16)]  # barrel


def _texture(rng, base, size: int = 128, contrast: float = 18.0) -> np.ndarray:
    """Low-frequency noise texture (floor, walls) so that surfaces are not uniform."""
    small = rng.normal(0, 1, (size // 8, size // 8, 1))
    import cv2

    noise = cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC)[..., None]
    fine = rng.normal(0, 0.35, (size, size, 1))
    return np.clip(np.asarray(base, float) + contrast * (noise + fine), 0, 255).astype(np.uint8)


def _plane(
    corners: np.ndarray, texture: np.ndarray, repeat: float, instance_id: int, name: str
) -> TexturedMesh:
    uv = np.array([[0, 0], [repeat, 0], [repeat, repeat], [0, repeat]], float)
    return TexturedMesh(corners, np.array([[0, 1, 2], [0, 2, 3]]), uv=uv, texture=texture,
                        instance_id=instance_id, name=name)  # fmt: skip


@dataclass
class Room:
    """A room's meshes, per-instance classes and the people's walking paths."""

    meshes: list[TexturedMesh]
    dynamic: list[TexturedMesh]
    classes: dict[int, int]  # instance id -> 0-based class index
    people_paths: dict[int, tuple[np.ndarray, np.ndarray, float]]  # id -> (start xy, end xy, speed m/s)
    size: float
    height: float


def build_room(cfg: IndoorConfig, rng: np.random.Generator) -> Room:
    """Place the walls, pillars and objects of one room (non-overlapping footprints)."""
    L, H = cfg.room_size_m, cfg.room_height_m
    meshes, dynamic, classes, paths = [], [], {}, {}
    next_id = [1]

    def new_id(cls: str) -> int:
        i = next_id[0]
        next_id[0] += 1
        classes[i] = CLASSES.index(cls)
        return i

    floor_tex = _texture(rng, rng.choice([[120, 120, 125], [150, 130, 100], [90, 95, 100]]), contrast=14)
    meshes.append(
        _plane(np.array([[0, 0, 0], [L, 0, 0], [L, L, 0], [0, L, 0]], float), floor_tex, L / 2, 0, "floor")
    )
    ceil_tex = _texture(rng, [200, 200, 205], contrast=6)
    meshes.append(
        _plane(np.array([[0, 0, H], [0, L, H], [L, L, H], [L, 0, H]], float), ceil_tex, L / 2, 0, "ceiling")
    )
    wall_base = rng.choice([[190, 190, 185], [170, 180, 190], [200, 185, 160]])
    walls = [
        [[0, 0, 0], [L, 0, 0], [L, 0, H], [0, 0, H]],
        [[L, 0, 0], [L, L, 0], [L, L, H], [L, 0, H]],
        [[L, L, 0], [0, L, 0], [0, L, H], [L, L, H]],
        [[0, L, 0], [0, 0, 0], [0, 0, H], [0, L, H]],
    ]
    for k, corners in enumerate(walls):  # each wall is one Building instance
        tex = _texture(rng, _jitter(rng, wall_base, 10), contrast=10)
        meshes.append(_plane(np.array(corners, float), tex, 3.0, new_id("Building"), f"wall{k}"))
    occupied: list[tuple[float, float, float]] = []  # (x, y, radius)

    def place(radius: float, margin: float = 0.4) -> tuple[float, float] | None:
        for _ in range(60):
            x, y = rng.uniform(margin + radius, L - margin - radius, 2)
            if all(np.hypot(x - ox, y - oy) > radius + r for ox, oy, r in occupied):
                occupied.append((x, y, radius))
                return float(x), float(y)
        return None

    for _ in range(rng.integers(cfg.pillars[0], cfg.pillars[1] + 1)):
        p = place(0.4, margin=1.5)
        if p:
            col = _jitter(rng, [175, 175, 170], 10)
            meshes.append(_merge([_box([*p, H / 2], (0.4, 0.4, H), 0.0, col)], new_id("Building"), "pillar"))
    for _ in range(rng.integers(cfg.tables[0], cfg.tables[1] + 1)):
        p = place(1.0)
        if not p:
            continue
        yaw = float(rng.choice([0.0, np.pi / 2]) + rng.normal(0, 0.1))
        parts, computer, _ = _table(rng, *p, yaw, with_computer=rng.random() < 0.75)
        meshes.append(_merge(parts, new_id("Table"), "table"))
        if computer:
            meshes.append(_merge(computer, new_id("Computer"), "computer"))
    for _ in range(rng.integers(cfg.chairs[0], cfg.chairs[1] + 1)):
        p = place(0.35)
        if p:
            meshes.append(_merge(_chair(rng, *p, rng.uniform(0, 2 * np.pi)), new_id("Chair"), "chair"))
    for _ in range(rng.integers(cfg.boxes[0], cfg.boxes[1] + 1)):
        size = rng.uniform(0.3, 0.8, 3) * [1, 1, 0.9]
        p = place(float(np.hypot(*size[:2]) / 2))
        if not p:
            continue
        col = _jitter(rng, [175, 130, 80], 18)
        yaw = rng.uniform(0, np.pi)
        meshes.append(_merge([_box([*p, size[2] / 2], tuple(size), yaw, col)], new_id("Box"), "box"))
        if rng.random() < 0.35:  # a second box stacked on top: its own instance
            s2 = size * rng.uniform(0.6, 0.9, 3)
            top = [p[0], p[1], size[2] + s2[2] / 2]
            meshes.append(
                _merge(
                    [_box(top, tuple(s2), yaw + rng.normal(0, 0.2), _jitter(rng, col, 10))],
                    new_id("Box"),
                    "box",
                )
            )
    for _ in range(rng.integers(cfg.clutter[0], cfg.clutter[1] + 1)):
        p = place(0.4)
        if p:
            meshes.append(_merge(_clutter(rng, *p), new_id("Other"), "other"))
    for _ in range(rng.integers(cfg.people[0], cfg.people[1] + 1)):
        i = new_id("People")
        dynamic.append(_merge(_person(rng), i, "person"))
        a = rng.uniform(1.0, L - 1.0, 2)
        b = rng.uniform(1.0, L - 1.0, 2)
        paths[i] = (a, b, float(rng.uniform(0.3, 1.0)))
    return Room(meshes, dynamic, classes, paths, L, H)


def person_pose(path: tuple[np.ndarray, np.ndarray, float], t: float) -> np.ndarray:
    """T_world_person at time t: walking back and forth between the path's two ends."""
    a, b, speed = path
    length = max(float(np.linalg.norm(b - a)), 1e-6)
    s = (speed * t) % (2 * length)
    forward = s <= length
    pos = a + (b - a) * ((s if forward else 2 * length - s) / length)
    heading = (b - a) if forward else (a - b)
    yaw = float(np.arctan2(heading[1], heading[0]))
    T = np.eye(4)
    T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    T[:3, 3] = [pos[0], pos[1], 0.0]
    return T


# --------------------------------------------------------------------------- flights


def flight_poses(
    cfg: IndoorConfig, rng: np.random.Generator, seconds: float, hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Smooth drone trajectory inside the room (timestamps [N], T_wc [N,4,4]).

    Position: a slow ellipse about the room centre with sinusoidal height and radius wobble
    (motion-capture-like: continuous, no jumps); yaw looks roughly at the centre with a sway,
    pitch 5-25 deg down, small roll. Camera frame: OpenCV (x right, y down, z forward).
    """
    n = max(int(round(seconds * hz)), 1)
    t = np.arange(n) / hz
    L = cfg.room_size_m
    c = L / 2
    phase = rng.uniform(0, 2 * np.pi)
    omega = rng.uniform(0.15, 0.3) * rng.choice([-1, 1])
    radius = rng.uniform(0.25, 0.38) * L + 0.06 * L * np.sin(0.37 * t + rng.uniform(0, 6))
    ang = phase + omega * t
    pos = np.stack([c + radius * np.cos(ang), c + radius * np.sin(ang) * rng.uniform(0.7, 1.0),
                    rng.uniform(1.0, 2.0) + 0.3 * np.sin(0.5 * t + rng.uniform(0, 6))], axis=1)  # fmt: skip
    to_centre = np.arctan2(c - pos[:, 1], c - pos[:, 0])
    yaw = to_centre + 0.5 * np.sin(0.4 * t + rng.uniform(0, 6)) + rng.normal(0, 0.15)
    pitch = np.deg2rad(rng.uniform(5, 20) + 5 * np.sin(0.3 * t))
    roll = np.deg2rad(2.0 * np.sin(0.9 * t))
    T = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):  # n poses of a few rotations each (not a per-pixel loop)
        cy, sy, cp, sp, cr, sr = (
            np.cos(yaw[k]),
            np.sin(yaw[k]),
            np.cos(pitch[k]),
            np.sin(pitch[k]),
            np.cos(roll[k]),
            np.sin(roll[k]),
        )
        fwd = np.array([cy * cp, sy * cp, -sp])  # camera z in the world
        right0 = np.array([sy, -cy, 0.0])
        down0 = np.cross(fwd, right0)
        right = cr * right0 + sr * down0
        down = np.cross(fwd, right)
        T[k, :3, :3] = np.stack([right, down, fwd], axis=1)
        T[k, :3, 3] = pos[k]
    return t, T


# --------------------------------------------------------------------------- writing


def _annotations(ids: np.ndarray, classes: dict[int, int], image_id: int, first_ann: int, min_pixels: int):
    present, counts = np.unique(ids[ids > 0], return_counts=True)
    anns = []
    for inst, n in zip(present, counts):
        if n < min_pixels or int(inst) not in classes:
            continue
        m = np.asfortranarray((ids == inst).astype(np.uint8))
        rle = mask_utils.encode(m)
        x, y, w, h = mask_utils.toBbox(rle).tolist()
        rle["counts"] = rle["counts"].decode("ascii")
        anns.append({"id": first_ann + len(anns), "image_id": image_id, "category_id": classes[int(inst)] + 1,
                     "segmentation": rle, "area": float(n), "bbox": [x, y, w, h], "iscrowd": 0,
                     "instance_id": int(inst)})  # fmt: skip
    return anns


def _categories() -> list[dict[str, Any]]:
    return [{"id": i + 1, "name": n, "supercategory": "indoor"} for i, n in enumerate(CLASSES)]


def write_flight(renderer, cfg: IndoorConfig, room: Room, scene, folder: Path, seq_name: str, room_name: str,
                 seconds: float, hz: float, rng: np.random.Generator, image_id0: int) -> dict[str, Any]:  # fmt: skip
    """Render one flight into ``folder``; returns its COCO dict (image ids from ``image_id0``)."""
    t, T_wc = flight_poses(cfg, rng, seconds, hz)
    cam = cfg.camera
    (folder / "rgb").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(parents=True, exist_ok=True)
    write_intrinsics(folder / "intrinsics.json", Intrinsics(cam, 1000.0))
    images, anns, names = [], [], []
    for k in range(len(t)):
        name = f"{k:06d}"
        poses = {i: person_pose(p, float(t[k])) for i, p in room.people_paths.items()}
        T_cw = np.linalg.inv(T_wc[k])
        out = renderer.render(scene, cam, T_cw, object_poses=poses, near=0.05, far=50.0, ids=True)
        depth = out.depth.astype(np.float64)
        noise = cfg.depth_noise_per_m2 * depth**2 * rng.standard_normal(depth.shape)
        depth = np.where((depth > 0) & (depth < cfg.max_depth_m), depth + noise, 0.0)
        write_rgb(folder / "rgb" / f"{name}.png", out.rgb)
        write_depth_png(folder / "depth" / f"{name}.png", depth, 1000.0)
        image_id = image_id0 + k
        images.append({"id": image_id, "file_name": f"{seq_name}/rgb/{name}.png", "width": cam.width,
                       "height": cam.height, "sequence": room_name, "flight": seq_name,
                       "timestamp_s": float(t[k]), "depth_file": f"{seq_name}/depth/{name}.png"})  # fmt: skip
        anns += _annotations(out.ids, room.classes, image_id, len(anns) + 1, cfg.min_mask_pixels)
        names.append(name)
    write_poses(folder / "poses.csv", t, names, T_wc)
    coco = {"info": {"description": f"uavloc synthetic indoor flight {seq_name}"}, "images": images,
            "annotations": anns, "categories": _categories()}  # fmt: skip
    write_json_atomic(folder / "annotations.json", coco, indent=None)
    write_json_atomic(folder / "done.json", {"frames": len(t), "hz": hz, "annotations": len(anns)})
    return coco


def _flights(cfg: IndoorConfig) -> list[tuple[str, float, float]]:
    out = []
    if cfg.mapping_seconds > 0:
        out.append(("mapping", cfg.mapping_seconds, cfg.mapping_hz))
    if cfg.testing_seconds > 0:
        out.append(("testing", cfg.testing_seconds, cfg.testing_hz))
    return out


def write_indoor_dataset(
    root: str | os.PathLike, cfg: IndoorConfig = IndoorConfig(), shard: tuple[int, int] = (0, 1)
) -> Path:
    """Generate rooms ``shard[0]::shard[1]`` into ``root`` (resumable), then merge every finished flight."""
    from uavloc.render import Renderer, Scene

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    flights = _flights(cfg)
    if not flights:
        raise ValueError("IndoorConfig: mapping_seconds and testing_seconds are both 0; nothing to render")
    per_room = sum(int(round(s * hz)) for _, s, hz in flights)
    with Renderer(cfg.width, cfg.height, background=(0, 0, 0)) as renderer:
        for r in range(shard[0], cfg.rooms, shard[1]):
            rng = np.random.default_rng([cfg.seed, r])
            room = build_room(cfg, rng)
            scene = None
            for j, (kind, seconds, hz) in enumerate(flights):
                seq = f"room{r:03d}_{kind}"
                folder = root / seq
                flight_rng = np.random.default_rng([cfg.seed, r, j + 1])
                if (folder / "done.json").is_file():
                    continue
                if scene is None:
                    scene = Scene()
                    for m in room.meshes:
                        scene.add_mesh(m)
                    for m in room.dynamic:
                        scene.add_mesh(m, dynamic=True)
                image_id0 = 1 + r * (per_room + 1) + sum(int(round(s * h)) for _, s, h in flights[:j])
                write_flight(
                    renderer,
                    cfg,
                    room,
                    scene,
                    folder,
                    seq,
                    f"room{r:03d}",
                    seconds,
                    hz,
                    flight_rng,
                    image_id0,
                )
            if scene is not None:
                renderer.release_scene(scene)
    if shard[1] == 1:
        merge_indoor(root, cfg)
    return root


def merge_indoor(root: str | os.PathLike, cfg: IndoorConfig | None = None) -> Path:
    """Merge every finished flight's COCO file into ``root/annotations.json`` (+ manifest)."""
    root = Path(root)
    images, anns = [], []
    flights = sorted(p.parent for p in root.glob("*/done.json"))
    for folder in flights:
        coco = json.loads((folder / "annotations.json").read_text(encoding="utf-8"))
        offset = len(anns)
        for a in coco["annotations"]:
            a["id"] += offset
        images += coco["images"]
        anns += coco["annotations"]
    coco = {"info": {"description": "uavloc synthetic indoor RGB-D rooms"}, "images": images,
            "annotations": anns, "categories": _categories()}  # fmt: skip
    write_json_atomic(root / "annotations.json", coco, indent=None)
    manifest = {"format": FORMAT, "format_version": FORMAT_VERSION, "class_names": CLASSES, "units": "m",
                "depth": "uint16 PNG, metres = value / 1000", "poses": "T_wc, camera-to-world, OpenCV camera",
                "frame": "room-local ENU-like (x, y on the floor, z up)",
                "flights": [f.name for f in flights], "frames": len(images), "instances": len(anns),
                "generator": asdict(cfg) if cfg is not None else None}  # fmt: skip
    write_json_atomic(root / "manifest.json", manifest)
    return root / "annotations.json"
