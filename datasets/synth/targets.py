"""Moving ground targets: vehicles driving along roads, people walking along streets, with ground truth.

Each target is a small box mesh (vertex colours, one instance id >= 1) drawn as a dynamic mesh at
its per-frame pose; its track (ENU and WGS84) is exact. Per frame its reference point - the box
centre - is projected with the camera (`PinholeCamera.project`) and marked visible when the id
buffer shows the target within ``visible_radius_px`` of that pixel (occluded by a building, a tree
or out of the image otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uavloc.geometry import PinholeCamera, transform_points

from .world.markings import normals, resample
from .world.plan import ROAD_MAIN, ROAD_STREET, Polyline

KINDS = ("car", "truck", "person")
SIZES = {"car": (4.5, 1.85, 1.5), "truck": (9.0, 2.5, 3.2), "person": (0.5, 0.45, 1.75)}
SPEEDS = {"car": (8.0, 15.0), "truck": (7.0, 12.0), "person": (1.1, 1.7)}
BODY_COLOURS = np.array(
    [(235, 235, 230), (25, 25, 28), (160, 162, 168), (90, 92, 98), (165, 25, 22), (30, 55, 120), (200, 200, 195),
     (60, 70, 55), (210, 150, 40)], np.uint8,
)  # fmt: skip


@dataclass(frozen=True)
class TargetConfig:
    vehicles: int = 6
    trucks: int = 1
    people: int = 6
    near_m: float = 500.0  # targets start on roads within this distance of the flight centre
    visible_radius_px: int = 1


@dataclass
class TargetTrack:
    """One target: id (instance id, >= 1), kind, box size (l, w, h m), per-frame ENU position of its
    ground contact point ``[N, 3]`` and heading (compass rad)."""

    target_id: int
    kind: str
    size: tuple[float, float, float]
    position: np.ndarray
    heading: np.ndarray
    colour: tuple[int, int, int] = (200, 200, 200)
    meta: dict = field(default_factory=dict)

    def centre(self) -> np.ndarray:
        """Reference points ``[N, 3]``: the box centre (half the height above the ground point)."""
        return self.position + np.array([0.0, 0.0, self.size[2] / 2])

    def T_world_object(self) -> np.ndarray:
        """``[N, 4, 4]`` object (x forward, y left, z up; origin at the ground point) -> ENU."""
        n = len(self.heading)
        yaw_enu = np.pi / 2 - self.heading  # compass heading -> angle from east
        c, s = np.cos(yaw_enu), np.sin(yaw_enu)
        T = np.zeros((n, 4, 4))
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
        T[:, 2, 2] = T[:, 3, 3] = 1.0
        T[:, :3, 3] = self.position
        return T


def box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box: 8 vertices, 12 triangles (outward)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ],
        float,
    )
    f = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ]
    )
    return v, f


def target_mesh(track: TargetTrack, brightness: float = 1.0):
    """The `uavloc.map.TexturedMesh` of a target in its object frame (vertex colours; ``brightness``
    scales them, e.g. nearly 0 for the night emission render, where a car must not glow)."""
    from uavloc.map import TexturedMesh

    L, W, H = track.size
    col = np.asarray(track.colour, np.float64)
    parts = []
    if track.kind == "person":
        parts.append((box(np.array([-L / 2, -W / 2, 0]), np.array([L / 2, W / 2, H * 0.5])), col * 0.5))
        parts.append((box(np.array([-L / 2, -W / 2, H * 0.5]), np.array([L / 2, W / 2, H])), col))
    else:
        body_h = H * (0.6 if track.kind == "car" else 1.0)
        parts.append((box(np.array([-L / 2, -W / 2, 0.15]), np.array([L / 2, W / 2, body_h])), col))
        if track.kind == "car":
            parts.append(
                (
                    box(np.array([-L * 0.25, -W * 0.45, body_h]), np.array([L * 0.2, W * 0.45, H])),
                    col * 0.45 + 20,
                )
            )
        else:
            parts.append(
                (box(np.array([L / 2 - 2.2, -W / 2, 0.15]), np.array([L / 2, W / 2, H * 0.85])), col * 0.7)
            )
    verts, faces, colours, off = [], [], [], 0
    for (v, f), c in parts:
        verts.append(v)
        faces.append(f + off)
        shade = np.where(v[:, 2] >= v[:, 2].max() - 1e-9, 1.0, 0.75)[:, None]  # lit tops
        colours.append(np.clip(c[None, :] * shade * brightness, 0, 255))
        off += len(v)
    return TexturedMesh(
        np.concatenate(verts),
        np.concatenate(faces),
        instance_id=track.target_id,
        name=f"{track.kind}_{track.target_id}",
        vertex_colors=np.concatenate(colours).astype(np.uint8),
    )


def _drive(
    line: np.ndarray, s0: float, speed: float, t: np.ndarray, lateral: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[N, 2]`` and compass headings along ``line`` from arc length ``s0`` (ping-pong at the ends)."""
    pts, s = resample(line, 1.0)
    L = s[-1]
    travel = s0 + speed * t
    period = 2 * L
    m = np.mod(travel, period)
    forward = m <= L
    arc = np.where(forward, m, period - m)
    x = np.interp(arc, s, pts[:, 0])
    y = np.interp(arc, s, pts[:, 1])
    nrm = normals(pts)
    nx, ny = np.interp(arc, s, nrm[:, 0]), np.interp(arc, s, nrm[:, 1])
    side = np.where(forward, -1.0, 1.0)  # drive on the right
    x, y = x + side * lateral * nx, y + side * lateral * ny
    tx, ty = np.interp(arc, s, np.gradient(pts[:, 0])), np.interp(arc, s, np.gradient(pts[:, 1]))
    tx, ty = np.where(forward, tx, -tx), np.where(forward, ty, -ty)
    return np.stack([x, y], -1), np.unwrap(np.arctan2(tx, ty))


def make_targets(
    roads: list[Polyline],
    t: np.ndarray,
    centre_xy: np.ndarray,
    ground_z,
    rng: np.random.Generator,
    cfg: TargetConfig = TargetConfig(),
    first_id: int = 1,
) -> list[TargetTrack]:
    """Targets on roads near ``centre_xy``; ``ground_z(x, y)`` gives the bare-earth height (ENU z)."""
    drivable = [r for r in roads if r.kind in (ROAD_MAIN, ROAD_STREET) and r.length() > 60]
    walkable = [r for r in roads if r.kind == ROAD_STREET and r.length() > 40] or drivable
    tracks: list[TargetTrack] = []
    kinds = ["car"] * cfg.vehicles + ["truck"] * cfg.trucks + ["person"] * cfg.people
    for i, kind in enumerate(kinds):
        pool = walkable if kind == "person" else drivable
        if not pool:
            break
        # prefer roads passing near the centre
        dists = np.array([np.min(np.linalg.norm(r.xy - centre_xy, axis=1)) for r in pool])
        near = [r for r, d in zip(pool, dists) if d < cfg.near_m] or [pool[int(np.argmin(dists))]]
        road = near[int(rng.integers(0, len(near)))]
        pts, s = resample(road.xy, 1.0)
        closest = s[np.argmin(np.linalg.norm(pts - centre_xy, axis=1))]
        s0 = float(np.clip(closest + rng.uniform(-200, 200), 0, s[-1]))
        speed = rng.uniform(*SPEEDS[kind])
        lateral = road.width / 2 - 0.9 if kind == "person" else road.width / 4
        xy, heading = _drive(road.xy, s0, speed, t, lateral)
        z = ground_z(xy[:, 0], xy[:, 1])
        colour = tuple(int(c) for c in BODY_COLOURS[int(rng.integers(0, len(BODY_COLOURS)))])
        if kind == "person":
            colour = tuple(int(c) for c in rng.integers(30, 230, 3))
        tracks.append(
            TargetTrack(
                first_id + i,
                kind,
                SIZES[kind],
                np.concatenate([xy, z[:, None]], 1),
                heading,
                colour,
                {"speed_mps": float(speed), "road": road.kind},
            )  # fmt: skip
        )
    return tracks


@dataclass
class TargetObservation:
    """A target in one frame: pixel of its reference point, whether the id buffer shows it, its ENU centre."""

    target_id: int
    u: float
    v: float
    visible: bool
    centre_enu: np.ndarray


def observe(
    tracks: list[TargetTrack],
    frame: int,
    camera: PinholeCamera,
    T_cw: np.ndarray,
    ids: np.ndarray | None,
    radius: int = 1,
) -> list[TargetObservation]:
    """Targets whose reference point projects into the image in ``frame`` (visible from the id buffer)."""
    out = []
    for tr in tracks:
        X = tr.centre()[frame]
        uv, ok = camera.project(transform_points(T_cw, X))
        if not ok or not camera.in_image(uv):
            continue
        visible = False
        if ids is not None:
            c, r = int(np.floor(uv[0] + 0.5)), int(np.floor(uv[1] + 0.5))
            win = ids[max(0, r - radius) : r + radius + 1, max(0, c - radius) : c + radius + 1]
            visible = bool(np.any(win == tr.target_id))
        out.append(TargetObservation(tr.target_id, float(uv[0]), float(uv[1]), visible, X))
    return out
