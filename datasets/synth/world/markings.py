"""Paint and lights as world-space vectors: lane lines, dashes, parking stalls, ICAO-style runway markings
(threshold bars, 7-segment designation, centreline, touchdown zone, aiming points, edge lines), street
lamps and runway/approach lights.

Sizes follow ICAO Annex 14 roughly (a 45 m runway: 12 threshold bars 30 m x 1.8 m, 30 m centreline
stripes with 20 m gaps, aiming points 45 m x 10 m at 400 m); exact enough to look right from 500 ft.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .plan import ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY, Runway, WorldPlan


def resample(xy: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Polyline resampled every ``step`` m -> (points ``[n, 2]``, arc length ``[n]``)."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1], np.zeros(1)
    t = np.arange(0.0, s[-1] + 1e-9, step)
    return np.stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])], -1), t


def normals(xy: np.ndarray) -> np.ndarray:
    """Unit left normals ``[n, 2]`` of a polyline (central differences)."""
    d = np.gradient(xy, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    return np.stack([-d[:, 1], d[:, 0]], -1)


def offset(xy: np.ndarray, d: float) -> np.ndarray:
    return xy + d * normals(xy)


def dashes(xy: np.ndarray, dash: float, gap: float, step: float = 1.0) -> list[np.ndarray]:
    """The dash pieces of a dashed line along ``xy``."""
    pts, s = resample(xy, step)
    on = ((s % (dash + gap)) < dash).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on, [0]])))
    return [pts[a:b] for a, b in zip(edges[::2], edges[1::2]) if b - a >= 2]


def kerb_cars(
    plan: WorldPlan, spacing: float = 6.5, occupancy: float = 0.35, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cars parked along both kerbs of every street: centres ``[n, 2]``, unit directions ``[n, 2]``,
    colour indices ``[n]`` (into the ortho's car palette)."""
    rng = np.random.default_rng([plan.seed, 81, seed])
    cs, ds, ks = [], [], []
    for r in plan.roads:
        if r.kind != ROAD_STREET or len(r.xy) < 2:
            continue
        pts, s = resample(r.xy, spacing)
        if len(pts) < 3:
            continue
        nrm = normals(pts)
        tan = np.stack([nrm[:, 1], -nrm[:, 0]], -1)
        for side in (-1.0, 1.0):
            take = rng.uniform(size=len(pts)) < occupancy
            take[:2] = take[-2:] = False  # not in the junctions at the ends
            off = side * (r.width / 2 - 1.8 - 1.0)
            cs.append(pts[take] + off * nrm[take])
            ds.append(tan[take])
            ks.append(rng.integers(0, 1 << 16, int(take.sum())))
    if not cs:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64)
    return np.concatenate(cs), np.concatenate(ds), np.concatenate(ks)


@dataclass
class Paint:
    """Lines (polyline, width m) and filled polygons, per colour."""

    white_lines: list[tuple[np.ndarray, float]] = field(default_factory=list)
    yellow_lines: list[tuple[np.ndarray, float]] = field(default_factory=list)
    white_polys: list[np.ndarray] = field(default_factory=list)


def road_paint(plan: WorldPlan) -> Paint:
    """Edge lines and dashed centre lines of main roads, centre lines of streets, taxiway lines."""
    p = Paint()
    for r in plan.roads:
        if len(r.xy) < 2:
            continue
        pts, _ = resample(r.xy, 2.0)
        if len(pts) < 3:
            continue
        if r.kind == ROAD_MAIN:
            for side in (-1, 1):
                p.white_lines.append((offset(pts, side * (r.width / 2 - 0.5)), 0.2))
            p.white_lines += [(d, 0.15) for d in dashes(pts, 3.0, 9.0)]
        elif r.kind == ROAD_STREET:
            p.white_lines += [(d, 0.12) for d in dashes(pts, 2.0, 6.0)]
        elif r.kind == ROAD_TAXIWAY:
            p.yellow_lines.append((pts, 0.3))
            for side in (-1, 1):
                p.yellow_lines.append((offset(pts, side * (r.width / 2 - 1.0)), 0.3))
    for lot in plan.parking:
        p.white_lines += [(line, 0.15) for line in parking_stalls(lot)]
    return p


def lot_frame(lot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Origin, unit axes along the first and second edges, and their lengths, of a 4-corner lot."""
    o = lot[0]
    a, b = lot[1] - lot[0], lot[3] - lot[0]
    la, lb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return o, a / max(la, 1e-9), b / max(lb, 1e-9), la, lb


PARKING_ROW_M = 16.0  # one aisle of two stall rows: 5 m stalls, 6 m lane
PARKING_STALL_M = 2.5


def parking_stalls(lot: np.ndarray) -> list[np.ndarray]:
    """Stall separator lines of a lot: double rows of 5 m x 2.5 m stalls across the first edge."""
    o, ea, eb, la, lb = lot_frame(lot)
    lines = []
    for r0 in np.arange(2.0, lb - PARKING_ROW_M + 1e-9, PARKING_ROW_M):
        for band in (r0, r0 + PARKING_ROW_M - 5.0):
            for s in np.arange(2.0, la - 2.0 + 1e-9, PARKING_STALL_M):
                lines.append(np.stack([o + s * ea + band * eb, o + s * ea + (band + 5.0) * eb]))
    return lines


# ----------------------------------------------------------------------------------------------- runway

_SEGMENTS = {  # 7-segment digits: a b c d e f g
    "0": "abcdef", "1": "bc", "2": "abdeg", "3": "abcdg", "4": "bcfg",
    "5": "acdfg", "6": "acdefg", "7": "abc", "8": "abcdefg", "9": "abcdfg",
}  # fmt: skip


def _digit_boxes(ch: str, w: float, h: float, t: float) -> list[tuple[float, float, float, float]]:
    """Segments of one digit as boxes (x0, x1, y0, y1) in a w x h cell, stroke t (x right, y up)."""
    boxes = {
        "a": (0, w, h - t, h), "g": (0, w, h / 2 - t / 2, h / 2 + t / 2), "d": (0, w, 0, t),
        "b": (w - t, w, h / 2, h), "c": (w - t, w, 0, h / 2), "f": (0, t, h / 2, h), "e": (0, t, 0, h / 2),
    }  # fmt: skip
    return [boxes[s] for s in _SEGMENTS[ch]]


def _runway_end(rw: Runway, forward: bool) -> list[np.ndarray]:
    """Polygons of the markings at one end (threshold at a = 0 landing forward, or at a = L landing back)."""
    L, W = rw.length, rw.width

    def rect(a0, a1, c0, c1):
        if forward:
            return rw.rect(a0, a1, c0, c1)
        return rw.rect(L - a1, L - a0, -c1, -c0)

    polys = []
    n_bars = 12 if W >= 45 else 8
    bar_w, inner = 1.8, 3.6
    for k in range(n_bars // 2):
        c = inner / 2 + k * 2 * bar_w
        polys += [rect(6, 36, c, c + bar_w), rect(6, 36, -c - bar_w, -c)]
    heading = rw.heading if forward else rw.heading + np.pi
    compass = (90.0 - np.degrees(heading)) % 360.0
    n = int(round(compass / 10.0)) % 36
    text = f"{n if n else 36:02d}"
    dw, dh, stroke, space = 4.5, 9.0, 0.9, 2.0
    total = len(text) * dw + (len(text) - 1) * space
    for i, ch in enumerate(text):
        x0 = -total / 2 + i * (dw + space)  # pilot's x to the right = -c
        for bx0, bx1, by0, by1 in _digit_boxes(ch, dw, dh, stroke):
            polys.append(rect(48 + by0, 48 + by1, -(x0 + bx1), -(x0 + bx0)))
    for a in (150.0, 450.0, 600.0, 750.0, 900.0):  # touchdown zone pairs
        if a + 22.5 < L / 2:
            for c in (9.0, 12.0):
                polys += [rect(a, a + 22.5, c, c + 1.8), rect(a, a + 22.5, -c - 1.8, -c)]
    polys += [rect(400, 445, 6.0, 16.0), rect(400, 445, -16.0, -6.0)]  # aiming points
    return polys


def runway_paint(rw: Runway) -> Paint:
    p = Paint()
    for forward in (True, False):
        p.white_polys += _runway_end(rw, forward)
    L, W = rw.length, rw.width
    for a in np.arange(70.0, L - 100.0, 50.0):
        p.white_polys.append(rw.rect(a, min(a + 30.0, L - 70.0), -0.45, 0.45))
    for side in (-1, 1):
        c = side * (W / 2 - 0.45)
        p.white_polys.append(rw.rect(0, L, c - 0.45, c + 0.45))
    return p


# ----------------------------------------------------------------------------------------------- lights


@dataclass
class Lights:
    """Point lights on the ground: positions ``[n, 2]``, colours ``[n, 3]`` (0-1), radii (m), intensities."""

    xy: np.ndarray
    rgb: np.ndarray
    radius: np.ndarray
    power: np.ndarray

    @classmethod
    def concat(cls, parts: list[Lights]) -> Lights:
        parts = [p for p in parts if len(p.xy)]
        if not parts:
            return cls(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
        return cls(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in ("xy", "rgb", "radius", "power"))
        )


SODIUM = (1.0, 0.62, 0.28)
LED = (0.92, 0.93, 1.0)


def street_lamps(plan: WorldPlan, spacing: float = 32.0) -> Lights:
    """Lamps along main roads (sodium) and streets (LED), alternating sides."""
    parts = []
    for r in plan.roads:
        if r.kind not in (ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY) or len(r.xy) < 2:
            continue
        pts, s = resample(r.xy, spacing)
        if len(pts) < 2:
            continue
        side = np.where(np.arange(len(pts)) % 2 == 0, 1.0, -1.0)
        xy = pts + normals(pts) * (side * (r.width / 2 + 0.5))[:, None]
        colour = SODIUM if r.kind == ROAD_MAIN else LED
        n = len(xy)
        parts.append(Lights(xy, np.tile(colour, (n, 1)), np.full(n, 9.0), np.full(n, 1.0)))
    return Lights.concat(parts)


def runway_lights(rw: Runway) -> Lights:
    """Edge lights every 60 m, green threshold / red end bars, and a 900 m approach light system."""
    pts, cols = [], []
    for a in np.arange(0.0, rw.length + 1e-9, 60.0):
        for c in (-rw.width / 2 - 1.5, rw.width / 2 + 1.5):
            pts.append(rw.point(a, c))
            cols.append((1.0, 0.95, 0.8))
    for c in np.linspace(-rw.width / 2, rw.width / 2, 12):
        pts += [rw.point(-1.0, c), rw.point(rw.length + 1.0, c)]
        cols += [(0.2, 1.0, 0.3), (1.0, 0.15, 0.1)]
    for a in np.arange(-900.0, -29.0, 30.0):  # centreline barrettes, crossbar at 300 m
        for c in np.linspace(-2.0, 2.0, 5):
            pts.append(rw.point(a, c))
            cols.append((1.0, 1.0, 0.95))
    for c in np.linspace(-15.0, 15.0, 13):
        pts.append(rw.point(-300.0, c))
        cols.append((1.0, 1.0, 0.95))
    n = len(pts)
    return Lights(np.array(pts), np.array(cols, float), np.full(n, 1.6), np.full(n, 4.0))
