"""The vector plan of a region: terrain fields, rivers, roads, towns with buildings, farmsteads, runway.

Everything here is resolution-free (ENU metres, polylines, rectangles, noise lattices); the DSM,
the orthophoto and the meshes are all drawn from one plan, so they agree. The random streams are
spawned from ``SeedSequence([seed, crc32(name)])`` in a fixed order: (name, seed) -> the same plan.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from .noise import Extent, FBm
from .regions import RegionSpec

# roof styles (Buildings.roof)
ROOF_FLAT, ROOF_GABLE, ROOF_INDUSTRIAL = 0, 1, 2
# road kinds
ROAD_MAIN, ROAD_STREET, ROAD_TRACK, ROAD_TAXIWAY = "main", "street", "track", "taxiway"


@dataclass
class Polyline:
    """An ENU polyline ``[N, 2]`` with a width (m) and a kind."""

    xy: np.ndarray
    width: float
    kind: str

    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.xy, axis=0), axis=1)))


@dataclass
class Buildings:
    """Oriented boxes, one entry per building: centre, size along/across its axis, axis angle (rad from
    east), eave height above its base, ridge rise (0 = flat), roof style and colour (RGB 0-1)."""

    cx: np.ndarray
    cy: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    angle: np.ndarray
    height: np.ndarray
    ridge: np.ndarray
    roof: np.ndarray
    color: np.ndarray

    @classmethod
    def empty(cls) -> Buildings:
        z = np.zeros(0)
        return cls(z, z, z, z, z, z, z, np.zeros(0, np.int64), np.zeros((0, 3)))

    @classmethod
    def concat(cls, parts: list[Buildings]) -> Buildings:
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__))

    def __len__(self) -> int:
        return len(self.cx)

    def corners(self) -> np.ndarray:
        """Footprint corners ``[n, 4, 2]`` counter-clockwise."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        hx, hy = self.sx / 2, self.sy / 2
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
        ux = local[None, :, 0] * hx[:, None]
        uy = local[None, :, 1] * hy[:, None]
        x = self.cx[:, None] + c[:, None] * ux - s[:, None] * uy
        y = self.cy[:, None] + s[:, None] * ux + c[:, None] * uy
        return np.stack([x, y], axis=-1)


@dataclass
class Town:
    cx: float
    cy: float
    radius: float
    angle: float
    industrial_sector: tuple[float, float] | None  # angular range (rad) of warehouses, if any
    lines_u: np.ndarray | None = None  # street positions in the town frame (m), set by the layout
    lines_v: np.ndarray | None = None


@dataclass
class Runway:
    """A runway from its landing threshold along ``heading`` (rad from east, counter-clockwise)."""

    x_thr: float
    y_thr: float
    heading: float
    length: float = 2400.0
    width: float = 45.0
    elevation: float = 0.0  # ENU z of the runway surface, set when the terrain is built

    @property
    def axis(self) -> np.ndarray:
        return np.array([np.cos(self.heading), np.sin(self.heading)])

    @property
    def normal(self) -> np.ndarray:
        return np.array([-np.sin(self.heading), np.cos(self.heading)])

    def point(self, along: float, across: float = 0.0) -> np.ndarray:
        """ENU xy of a point ``along`` metres past the threshold and ``across`` to the left."""
        return np.array([self.x_thr, self.y_thr]) + along * self.axis + across * self.normal

    def rect(self, a0: float, a1: float, c0: float, c1: float) -> np.ndarray:
        """Polygon ``[4, 2]`` of the runway-frame rectangle ``[a0, a1] x [c0, c1]``."""
        return np.stack([self.point(a0, c0), self.point(a1, c0), self.point(a1, c1), self.point(a0, c1)])

    @property
    def designation(self) -> str:
        """Runway number: the magnetic-ish heading (compass, from north) in tens of degrees."""
        compass = (90.0 - np.degrees(self.heading)) % 360.0
        n = int(round(compass / 10.0)) % 36
        return f"{n if n else 36:02d}"


@dataclass
class WorldPlan:
    spec: RegionSpec
    seed: int
    extent: Extent
    terrain_noise: FBm
    detail_noise: FBm
    forest_noise: FBm
    colour_noise: FBm
    rivers: list[Polyline]
    river_levels: list[np.ndarray]  # water-surface z per river vertex (m, before the datum shift)
    roads: list[Polyline]
    towns: list[Town]
    buildings: Buildings
    parking: list[np.ndarray]  # polygons [k, 2] of paved lots with cars
    parks: list[np.ndarray]  # polygons of green squares with trees
    yards: list[np.ndarray]  # polygons of paved farm yards / aprons
    field_zones: np.ndarray  # [z, 5]: seed x, seed y, angle, strip min, strip max
    runway: Runway | None
    datum: float = 0.0  # subtracted from raw terrain so the map's median ground is near z = 0
    streams: dict = field(default_factory=dict)

    @property
    def size(self) -> tuple[float, float]:
        return self.extent.x_max - self.extent.x_min, self.extent.y_max - self.extent.y_min


# ----------------------------------------------------------------------------------------------- terrain


def raw_terrain(
    plan_noise: FBm, spec: RegionSpec, x: np.ndarray, y: np.ndarray, res: float = 0.0
) -> np.ndarray:
    """Terrain height (m, before carving and datum) at points; the same formula as the rasters use."""
    n = plan_noise.points(x, y, res)
    return _shape_terrain(n, spec)


def _shape_terrain(n: np.ndarray, spec: RegionSpec) -> np.ndarray:
    if spec.ridged:
        return spec.relief_m * (1.0 - np.abs(n)) ** 2
    return spec.relief_m * 0.5 * (n + 1.0)


def shape_terrain(n: np.ndarray, spec: RegionSpec) -> np.ndarray:
    """Map raw fBm values to heights (public for the raster builders)."""
    return _shape_terrain(n, spec)


# ----------------------------------------------------------------------------------------------- helpers


def _meander(p0: np.ndarray, p1: np.ndarray, rng: np.random.Generator, amp: float, step: float) -> np.ndarray:
    """Polyline from p0 to p1 with smooth sideways meanders (sum of three random sines), one vertex per step."""
    d = p1 - p0
    length = float(np.linalg.norm(d))
    n = max(2, int(length / step) + 1)
    s = np.linspace(0.0, 1.0, n)
    normal = np.array([-d[1], d[0]]) / max(length, 1e-9)
    offset = np.zeros(n)
    for k in range(3):
        waves = rng.uniform(1.0, 3.5) * (k + 1)
        offset += amp / (k + 1) * np.sin(2 * np.pi * waves * s + rng.uniform(0, 2 * np.pi))
    offset *= np.sin(np.pi * s) ** 0.5 if amp > 0 else 0  # pinned at the ends
    return p0[None] + s[:, None] * d[None] + offset[:, None] * normal[None]


def _edge_point(ext: Extent, side: int, t: float, margin: float = 0.0) -> np.ndarray:
    """A point on side 0..3 (W, E, S, N) of the extent at fraction t, pushed ``margin`` outside."""
    x = ext.x_min + t * (ext.x_max - ext.x_min)
    y = ext.y_min + t * (ext.y_max - ext.y_min)
    return np.array(
        [
            [ext.x_min - margin, y],
            [ext.x_max + margin, y],
            [x, ext.y_min - margin],
            [x, ext.y_max + margin],
        ][side]
    )


def _point_segment_distance(p: np.ndarray, lines: list[np.ndarray]) -> np.ndarray:
    """Distance from points ``[n, 2]`` to the nearest segment of any polyline."""
    best = np.full(len(p), np.inf)
    for line in lines:
        a, b = line[:-1], line[1:]
        ab = b - a
        t = np.clip(
            np.einsum("pkd,kd->pk", p[:, None] - a[None], ab) / np.maximum((ab**2).sum(-1), 1e-12), 0, 1
        )
        proj = a[None] + t[..., None] * ab[None]
        best = np.minimum(best, np.linalg.norm(p[:, None] - proj, axis=-1).min(axis=1))
    return best


def _rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


# ----------------------------------------------------------------------------------------------- towns


def _town_buildings(
    town: Town, spec: RegionSpec, rng: np.random.Generator, palette: np.ndarray
) -> tuple[Buildings, list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Streets grid + buildings + parking lots + parks of one town (town frame u, v rotated by angle)."""
    R = town.radius
    block = rng.uniform(*spec.block_m)
    half_n = int(np.ceil(R / block)) + 1
    lines_u = (np.arange(-half_n, half_n + 1) + rng.uniform(-0.15, 0.15, 2 * half_n + 1)) * block
    lines_v = (np.arange(-half_n, half_n + 1) + rng.uniform(-0.15, 0.15, 2 * half_n + 1)) * block
    town.lines_u, town.lines_v = lines_u, lines_v
    rot = _rot(town.angle)
    centre = np.array([town.cx, town.cy])
    streets: list[np.ndarray] = []
    for lu in lines_u:  # streets along v at u = lu, chord of the town disc
        if abs(lu) < R:
            h = np.sqrt(R**2 - lu**2) * rng.uniform(0.75, 1.0)
            streets.append(centre + (rot @ np.array([[lu, -h], [lu, h]]).T).T)
    for lv in lines_v:
        if abs(lv) < R:
            h = np.sqrt(R**2 - lv**2) * rng.uniform(0.75, 1.0)
            streets.append(centre + (rot @ np.array([[-h, lv], [h, lv]]).T).T)

    rects: list[tuple] = []  # (u, v, su, sv, along_v, height, ridge, roof, colour index)
    parking, parks = [], []
    street_w = 10.0
    for i in range(len(lines_u) - 1):
        for j in range(len(lines_v) - 1):
            u0, u1 = lines_u[i] + street_w / 2, lines_u[i + 1] - street_w / 2
            v0, v1 = lines_v[j] + street_w / 2, lines_v[j + 1] - street_w / 2
            uc, vc = (u0 + u1) / 2, (v0 + v1) / 2
            r = np.hypot(uc, vc) / R
            if r > 1.0 or u1 - u0 < 20 or v1 - v0 < 20:
                continue
            block_poly = centre + (rot @ np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]]).T).T
            theta = np.arctan2(vc, uc) % (2 * np.pi)
            sector = town.industrial_sector
            industrial = sector is not None and r > 0.35 and (theta - sector[0]) % (2 * np.pi) < sector[1]
            roll = rng.uniform()
            if roll < 0.06:
                parks.append(block_poly)
                continue
            if r < 0.5 and roll < 0.16:
                parking.append(block_poly)
                continue
            if industrial:
                _warehouses(rects, u0, u1, v0, v1, rng)
            elif r < 0.38:
                _perimeter_block(rects, u0, u1, v0, v1, rng, spec, r)
            else:
                _houses(rects, u0, u1, v0, v1, rng, spec, keep=1.0 if r < 0.7 else (0.85 if r < 0.9 else 0.6))
    if not rects:
        return Buildings.empty(), streets, parking, parks
    a = np.array(rects, float)
    u, v, su, sv, along_v = a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4] > 0.5
    xy = centre[None] + (rot @ np.stack([u, v])).T
    angle = town.angle + np.where(along_v, np.pi / 2, 0.0)
    sx, sy = np.where(along_v, sv, su), np.where(along_v, su, sv)
    roof = a[:, 7].astype(np.int64)
    colour = palette[a[:, 8].astype(np.int64) % len(palette)] * rng.uniform(0.85, 1.15, (len(a), 1))
    return (
        Buildings(xy[:, 0], xy[:, 1], sx, sy, angle, a[:, 5], a[:, 6], roof, np.clip(colour, 0, 1)),
        streets,
        parking,
        parks,
    )


def _ridge(sx: float, sy: float, rng: np.random.Generator) -> float:
    return 0.5 * min(sx, sy) * np.tan(np.radians(rng.uniform(25, 45)))


def _houses(rects, u0, u1, v0, v1, rng, spec, keep):
    """Detached houses along the two long edges of a block, set back from the street, gardens behind."""
    long_u = (u1 - u0) >= (v1 - v0)
    a0, a1, b0, b1 = (u0, u1, v0, v1) if long_u else (v0, v1, u0, u1)
    lot = rng.uniform(14, 22)
    n = max(1, int((a1 - a0) // lot))
    centres = a0 + (np.arange(n) + 0.5) * (a1 - a0) / n
    for side, edge in ((1, b0), (-1, b1)):
        for c in centres:
            if rng.uniform() > keep:
                continue
            w, d = rng.uniform(8, min(14, lot - 3)), rng.uniform(7, 11)
            depth_c = edge + side * (rng.uniform(3, 7) + d / 2)
            if abs(depth_c - (b0 + b1) / 2) < d / 2 + 1:
                continue
            h = rng.uniform(*spec.house_m)
            roof = ROOF_GABLE if rng.uniform() < 0.8 else ROOF_FLAT
            ridge = _ridge(w, d, rng) if roof == ROOF_GABLE else 0.0
            pos = (c, depth_c) if long_u else (depth_c, c)
            size = (w, d) if long_u else (d, w)
            rects.append((*pos, *size, 0.0, h, ridge, roof, rng.integers(0, 64)))


def _perimeter_block(rects, u0, u1, v0, v1, rng, spec, r):
    """A closed city block: a ring of attached buildings of varied widths and heights around a courtyard."""
    depth = rng.uniform(10, 16)
    hmax = spec.tall_m[0] + (spec.tall_m[1] - spec.tall_m[0]) * (1 - r / 0.38) ** 1.5
    for side in range(4):
        if side < 2:  # along u at v0 / v1
            a0, a1 = u0, u1
            b = v0 + depth / 2 if side == 0 else v1 - depth / 2
        else:  # along v at u0 / u1 (inside the corners)
            a0, a1 = v0 + depth, v1 - depth
            b = u0 + depth / 2 if side == 2 else u1 - depth / 2
        pos = a0
        while pos < a1 - 4:
            w = min(rng.uniform(12, 32), a1 - pos)
            h = rng.uniform(spec.tall_m[0], max(spec.tall_m[0] + 1, hmax))
            c = pos + w / 2
            if side < 2:
                rects.append((c, b, w - 0.4, depth, 0.0, h, 0.0, ROOF_FLAT, rng.integers(0, 64)))
            else:
                rects.append((b, c, depth, w - 0.4, 0.0, h, 0.0, ROOF_FLAT, rng.integers(0, 64)))
            pos += w
    if rng.uniform() < 0.3 and u1 - u0 > 2 * depth + 12 and v1 - v0 > 2 * depth + 12:  # a courtyard block
        w, d = (u1 - u0) - 2 * depth - 8, (v1 - v0) - 2 * depth - 8
        rects.append(((u0 + u1) / 2, (v0 + v1) / 2, w, d, 0.0, rng.uniform(4, 8), 0.0, ROOF_FLAT, 1))


def _warehouses(rects, u0, u1, v0, v1, rng):
    """One to three big flat-roofed halls per block, leaving paved yard around them."""
    n = rng.integers(1, 4)
    span = (u1 - u0) / n
    for k in range(n):
        w = span * rng.uniform(0.55, 0.85)
        d = (v1 - v0) * rng.uniform(0.45, 0.8)
        c = u0 + (k + 0.5) * span
        vc = (v0 + v1) / 2 + rng.uniform(-0.1, 0.1) * (v1 - v0 - d)
        rects.append((c, vc, w, d, 0.0, rng.uniform(6, 13), 0.0, ROOF_INDUSTRIAL, rng.integers(0, 64)))


# ----------------------------------------------------------------------------------------------- palettes

ROOF_PALETTES = {
    "temperate": [
        (0.55, 0.22, 0.16),
        (0.42, 0.18, 0.14),
        (0.30, 0.30, 0.32),
        (0.62, 0.35, 0.24),
        (0.5, 0.5, 0.5),
    ],
    "arid": [
        (0.72, 0.42, 0.28),
        (0.80, 0.55, 0.40),
        (0.85, 0.80, 0.72),
        (0.62, 0.33, 0.22),
        (0.7, 0.7, 0.68),
    ],
    "autumn": [(0.35, 0.33, 0.35), (0.45, 0.20, 0.18), (0.28, 0.34, 0.40), (0.55, 0.50, 0.45)],
    "alpine": [(0.32, 0.30, 0.30), (0.45, 0.32, 0.22), (0.55, 0.55, 0.56), (0.38, 0.22, 0.16)],
    "lush": [
        (0.50, 0.22, 0.16),
        (0.30, 0.30, 0.33),
        (0.60, 0.36, 0.25),
        (0.40, 0.40, 0.42),
        (0.2, 0.3, 0.25),
    ],
}
FLAT_ROOF_COLOURS = [
    (0.55, 0.55, 0.53),
    (0.42, 0.42, 0.42),
    (0.68, 0.67, 0.63),
    (0.35, 0.36, 0.34),
    (0.78, 0.78, 0.76),
]


def roof_palette(spec: RegionSpec) -> np.ndarray:
    return np.array(ROOF_PALETTES.get(spec.palette, ROOF_PALETTES["temperate"]), float)


# ----------------------------------------------------------------------------------------------- plan


def plan_region(spec: RegionSpec, seed: int) -> WorldPlan:
    """Lay out one region (vectors and noise lattices only; no rasters)."""
    root = np.random.SeedSequence([int(seed), zlib.crc32(spec.name.encode())])
    s_terrain, s_detail, s_forest, s_colour, s_layout = root.spawn(5)
    sx, sy = spec.size_m
    ext = Extent(-sx / 2, -sy / 2, sx / 2, sy / 2)
    terrain = FBm(s_terrain, spec.hill_cell_m, ext, octaves=7, gain=0.48)
    detail = FBm(s_detail, 60.0, ext, octaves=4, gain=0.5)
    forest = FBm(s_forest, 500.0, ext, octaves=6, gain=0.55)
    colour_noise = FBm(s_colour, 250.0, ext, octaves=5, gain=0.55)
    rng = np.random.default_rng(s_layout)

    # datum: median raw ground on a coarse lattice -> the map's ground is near z = 0
    gx, gy = np.meshgrid(np.linspace(ext.x_min, ext.x_max, 48), np.linspace(ext.y_min, ext.y_max, 48))
    datum = float(np.median(raw_terrain(terrain, spec, gx, gy)))

    runway = None
    if spec.airport:
        heading = np.radians(rng.uniform(-4, 4))
        room = min(
            float(spec.extra.get("approach_room_m", 3600.0)), 0.55 * sx
        )  # approach area before the threshold
        length = min(2400.0, 0.8 * (sx - room))
        runway = Runway(ext.x_min + room, rng.uniform(-0.15, 0.15) * sy, heading, length=length)
        pts = np.stack([runway.point(a) for a in np.linspace(-300.0, runway.length + 300.0, 64)])
        runway.elevation = float(np.median(raw_terrain(terrain, spec, pts[:, 0], pts[:, 1]))) - datum

    # rivers: edge to edge, meandering; water level follows the smoothed, monotone terrain along it
    rivers, levels = [], []
    for _ in range(spec.rivers):
        side = int(rng.integers(0, 2)) * 2  # start W or S
        p0 = _edge_point(ext, side, rng.uniform(0.15, 0.85), 60)
        p1 = _edge_point(ext, side + 1, rng.uniform(0.15, 0.85), 60)
        line = _meander(p0, p1, rng, amp=rng.uniform(60, 200), step=8.0)
        if runway is not None:  # keep rivers away from the runway strip: shift them north/south
            along = (line - runway.point(0)) @ runway.axis
            across = (line - runway.point(0)) @ runway.normal
            on = (along > -3400) & (along < runway.length + 600) & (np.abs(across) < 400)
            if on.any():
                line = line + (np.sign(np.mean(across) + 1e-9) * 500 - 0) * runway.normal * on[:, None]
        width = rng.uniform(*spec.river_width_m)
        h = raw_terrain(terrain, spec, line[:, 0], line[:, 1])
        k = max(3, int(300 / 8.0))
        h = np.convolve(np.pad(h, k, mode="edge"), np.ones(2 * k + 1) / (2 * k + 1), mode="valid")
        h = np.minimum.accumulate(h) - 0.15 * spec.relief_m - 1.5
        rivers.append(Polyline(line, width, "river"))
        levels.append(h - datum)

    # towns: away from rivers, edges, the runway and each other
    palette = roof_palette(spec)
    towns: list[Town] = []
    river_lines = [r.xy for r in rivers]
    for _ in range(200):
        if len(towns) >= spec.towns:
            break
        radius = min(rng.uniform(*spec.town_radius_m), 0.45 * min(sx, sy))
        c = np.array(
            [
                rng.uniform(ext.x_min + radius, ext.x_max - radius),
                rng.uniform(ext.y_min + radius, ext.y_max - radius),
            ]
        )
        if river_lines and _point_segment_distance(c[None], river_lines)[0] < radius * 0.6:
            continue
        if any(np.hypot(c[0] - t.cx, c[1] - t.cy) < radius + t.radius + 100 for t in towns):
            continue
        if runway is not None:
            rel = c - runway.point(0)
            if abs(rel @ runway.normal) < radius + 450 and -3400 < rel @ runway.axis < runway.length + 800:
                continue
        sector = None
        if rng.uniform() < spec.industrial:
            sector = (rng.uniform(0, 2 * np.pi), rng.uniform(0.6, 1.4))
        towns.append(Town(float(c[0]), float(c[1]), float(radius), float(rng.uniform(0, np.pi / 2)), sector))

    roads: list[Polyline] = []
    # main roads: through town centres (or random points) edge to edge, gently curving
    anchors = [np.array([t.cx, t.cy]) for t in towns]
    for k in range(spec.main_roads):
        through = (
            anchors[k % len(anchors)]
            if anchors and k < 2 * len(anchors)
            else np.array([rng.uniform(ext.x_min, ext.x_max) * 0.6, rng.uniform(ext.y_min, ext.y_max) * 0.6])
        )
        ang = rng.uniform(0, np.pi)
        if runway is not None:  # keep main roads roughly parallel to the runway, offset from it
            ang = runway.heading + rng.uniform(-0.15, 0.15)
            through = runway.point(rng.uniform(0, runway.length), rng.choice([-1, 1]) * rng.uniform(500, 800))
        d = np.array([np.cos(ang), np.sin(ang)])
        span = 2 * max(sx, sy)
        a, b = through - span * d, through + span * d
        line = _meander(a, b, rng, amp=rng.uniform(10, 50), step=10.0)
        inside = (
            (line[:, 0] > ext.x_min - 50)
            & (line[:, 0] < ext.x_max + 50)
            & (line[:, 1] > ext.y_min - 50)
            & (line[:, 1] < ext.y_max + 50)
        )
        if inside.sum() >= 2:
            roads.append(Polyline(line[inside], rng.uniform(7.0, 9.0), ROAD_MAIN))
    links = set()
    for i, t in enumerate(towns):  # connect each town to its nearest neighbour (each pair once)
        if len(towns) < 2:
            break
        dist = [np.hypot(t.cx - o.cx, t.cy - o.cy) if j != i else np.inf for j, o in enumerate(towns)]
        j = int(np.argmin(dist))
        if (min(i, j), max(i, j)) in links:
            continue
        links.add((min(i, j), max(i, j)))
        o = towns[j]
        line = _meander(
            np.array([t.cx, t.cy]), np.array([o.cx, o.cy]), rng, amp=rng.uniform(10, 40), step=10.0
        )
        roads.append(Polyline(line, rng.uniform(6.5, 8.0), ROAD_MAIN))

    parts, parking, parks, yards = [], [], [], []
    for t in towns:
        b, streets, pk, pa = _town_buildings(t, spec, rng, palette)
        parts.append(b)
        roads += [Polyline(s, 9.0, ROAD_STREET) for s in streets]
        parking += pk
        parks += pa

    # farmsteads beside main roads: a house, barns, a yard and a driveway
    mains = [r for r in roads if r.kind == ROAD_MAIN]
    for _ in range(spec.farmsteads if mains else 0):
        road = mains[int(rng.integers(0, len(mains)))]
        i = int(rng.integers(1, len(road.xy) - 1))
        p, q = road.xy[i], road.xy[i + 1]
        tangent = (q - p) / max(np.linalg.norm(q - p), 1e-9)
        normal = np.array([-tangent[1], tangent[0]]) * rng.choice([-1, 1])
        c = p + normal * rng.uniform(45, 90)
        if any(np.hypot(*(c - [t.cx, t.cy])) < t.radius + 60 for t in towns):
            continue
        if river_lines and _point_segment_distance(c[None], river_lines)[0] < 80:
            continue
        if runway is not None and abs((c - runway.point(0)) @ runway.normal) < 300:
            continue
        ang = float(np.arctan2(tangent[1], tangent[0]))
        rect = []
        n_barn = int(rng.integers(1, 4))
        offsets = [(0.0, 0.0, rng.uniform(10, 14), rng.uniform(8, 11), ROOF_GABLE, rng.uniform(5, 7))]
        for k in range(n_barn):
            offsets.append(
                (
                    rng.uniform(18, 30) * (k + 1) * rng.choice([-1, 1]) * 0.7,
                    rng.uniform(-8, 18),
                    rng.uniform(18, 40),
                    rng.uniform(10, 18),
                    ROOF_GABLE if rng.uniform() < 0.6 else ROOF_INDUSTRIAL,
                    rng.uniform(5, 9),
                )
            )
        R2 = _rot(ang)
        for du, dv, w, dd, roof, h in offsets:
            xy = c + R2 @ np.array([du, dv])
            ridge = _ridge(w, dd, rng) if roof == ROOF_GABLE else 0.0
            colour = (
                palette[int(rng.integers(0, len(palette)))]
                if roof == ROOF_GABLE
                else np.array(FLAT_ROOF_COLOURS[int(rng.integers(0, len(FLAT_ROOF_COLOURS)))])
            )
            rect.append((xy[0], xy[1], w, dd, ang, h, ridge, roof, *colour))
        a = np.array(rect, float)
        parts.append(
            Buildings(
                a[:, 0],
                a[:, 1],
                a[:, 2],
                a[:, 3],
                a[:, 4],
                a[:, 5],
                a[:, 6],
                a[:, 7].astype(np.int64),
                a[:, 8:11],
            )
        )
        yard = c + (R2 @ np.array([[-45, -20], [45, -20], [45, 35], [-45, 35]], float).T).T
        yards.append(yard)
        roads.append(Polyline(np.stack([c - normal * 10, p]), 4.0, ROAD_TRACK))

    if runway is not None:
        # taxiway parallel to the runway with connectors, and an apron with hangars
        off = 180.0
        roads.append(
            Polyline(np.stack([runway.point(0, off), runway.point(runway.length, off)]), 23.0, ROAD_TAXIWAY)
        )
        for a in (0.0, runway.length * 0.5, runway.length):
            roads.append(Polyline(np.stack([runway.point(a, 0), runway.point(a, off)]), 23.0, ROAD_TAXIWAY))
        apron = runway.rect(runway.length * 0.3, runway.length * 0.3 + 400, off + 15, off + 200)
        yards.append(apron)
        hangars = []
        for k in range(4):
            p = runway.point(runway.length * 0.3 + 50 + k * 90, off + 260)
            hangars.append(
                (
                    p[0],
                    p[1],
                    60.0,
                    45.0,
                    runway.heading,
                    rng.uniform(10, 16),
                    0.0,
                    ROOF_INDUSTRIAL,
                    0.6,
                    0.62,
                    0.64,
                )
            )
        a = np.array(hangars)
        parts.append(
            Buildings(
                a[:, 0],
                a[:, 1],
                a[:, 2],
                a[:, 3],
                a[:, 4],
                a[:, 5],
                a[:, 6],
                a[:, 7].astype(np.int64),
                a[:, 8:11],
            )
        )

    buildings = Buildings.concat(parts)
    # flat roofs get grey/bitumen colours rather than tile colours
    flat = buildings.roof != ROOF_GABLE
    if flat.any():
        greys = np.array(FLAT_ROOF_COLOURS)[rng.integers(0, len(FLAT_ROOF_COLOURS), int(flat.sum()))]
        buildings.color[flat] = np.clip(greys * rng.uniform(0.9, 1.1, (int(flat.sum()), 1)), 0, 1)
    buildings = _drop_conflicts(
        buildings, rivers, [r for r in roads if r.kind in (ROAD_MAIN, ROAD_TAXIWAY)], runway
    )

    zones = []
    for _ in range(max(1, spec.field_zones)):
        zones.append(
            (
                rng.uniform(ext.x_min, ext.x_max),
                rng.uniform(ext.y_min, ext.y_max),
                rng.uniform(0, np.pi),
                spec.field_m[0],
                spec.field_m[1],
            )
        )
    return WorldPlan(
        spec=spec,
        seed=int(seed),
        extent=ext,
        terrain_noise=terrain,
        detail_noise=detail,
        forest_noise=forest,
        colour_noise=colour_noise,
        rivers=rivers,
        river_levels=levels,
        roads=roads,
        towns=towns,
        buildings=buildings,
        parking=parking,
        parks=parks,
        yards=yards,
        field_zones=np.array(zones, float),
        runway=runway,
        datum=datum,
    )


def _drop_conflicts(
    b: Buildings, rivers: list[Polyline], roads: list[Polyline], runway: Runway | None
) -> Buildings:
    """Remove buildings standing in a river, on a main road or taxiway, or in the runway strip."""
    keep = np.ones(len(b), bool)
    if len(b) and roads:
        d = _point_segment_distance(np.stack([b.cx, b.cy], 1), [r.xy for r in roads])
        keep &= d > max(r.width for r in roads) / 2 + 0.5 * np.hypot(b.sx, b.sy) + 2
    if len(b) and rivers:
        d = _point_segment_distance(np.stack([b.cx, b.cy], 1), [r.xy for r in rivers])
        w = max(r.width for r in rivers)
        keep &= d > w / 2 + 0.6 * np.hypot(b.sx, b.sy) + 5
    if len(b) and runway is not None:
        rel = np.stack([b.cx, b.cy], 1) - runway.point(0)
        keep &= ~(
            (np.abs(rel @ runway.normal) < 160)
            & (rel @ runway.axis > -3300)
            & (rel @ runway.axis < runway.length + 300)
        )
    return Buildings(*(getattr(b, f)[keep] for f in Buildings.__dataclass_fields__))
