"""Land-cover rasters of a plan on any grid: water, roads, buildings, towns, forest, field parcels.

Each function draws world-space vectors or evaluates world-space fields, so the 2 m DSM and the
0.5 m orthophoto of one plan agree up to their resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .grid import Grid
from .noise import hash01
from .plan import ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY, ROAD_TRACK, WorldPlan

ROAD_CLASSES = {ROAD_TRACK: 1, ROAD_MAIN: 2, ROAD_STREET: 3, ROAD_TAXIWAY: 4}
RUNWAY_CLASS = 5


@dataclass
class Water:
    """``bank`` = signed distance (m) to the nearest river bank (< 0 in water); ``level`` = water
    surface z of the nearest river centreline point; ``half`` = that river's half width."""

    bank: np.ndarray
    level: np.ndarray
    centre_dist: np.ndarray
    half: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        return self.bank < 0


def water(plan: WorldPlan, g: Grid) -> Water:
    """Distance fields of all rivers on ``g`` (nearest river wins)."""
    bank = np.full(g.shape, np.float32(1e9))
    level = np.zeros(g.shape, np.float32)
    centre = np.full(g.shape, np.float32(1e9))
    half = np.ones(g.shape, np.float32)
    for river, lv in zip(plan.rivers, plan.river_levels):
        src = np.full(g.shape, 255, np.uint8)
        values = np.zeros(g.shape, np.float32)
        px = g.to_pixel(river.xy)
        for k in range(len(px) - 1):
            p0 = tuple(np.round(px[k] * 16).astype(np.int64).tolist())
            p1 = tuple(np.round(px[k + 1] * 16).astype(np.int64).tolist())
            cv2.line(src, p0, p1, 0, 1, cv2.LINE_8, 4)
            cv2.line(values, p0, p1, float(lv[k]), 1, cv2.LINE_8, 4)
        if (src == 0).sum() == 0:
            continue
        dist, labels = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        src_values = values[src == 0]  # labels number the zero pixels in row-major order
        lvl = src_values[np.clip(labels - 1, 0, len(src_values) - 1)]
        d = dist * np.float32(g.res)
        b = d - np.float32(river.width / 2)
        closer = b < bank
        bank = np.where(closer, b, bank)
        level = np.where(closer, lvl, level)
        centre = np.where(closer, d, centre)
        half = np.where(closer, np.float32(river.width / 2), half)
    return Water(bank, level, centre, half)


def roads(plan: WorldPlan, g: Grid, extra_m: float = 0.0, kinds: tuple[str, ...] | None = None) -> np.ndarray:
    """uint8 road class raster (0 = none), each road widened by ``extra_m``; later classes overwrite."""
    out = np.zeros(g.shape, np.uint8)
    for kind in (ROAD_TRACK, ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY):
        if kinds is not None and kind not in kinds:
            continue
        lines = [r for r in plan.roads if r.kind == kind]
        g.draw_polylines(out, [r.xy for r in lines], [r.width + extra_m for r in lines], ROAD_CLASSES[kind])
    if plan.runway is not None and (kinds is None or "runway" in kinds):
        rw = plan.runway
        g.fill_polygons(
            out, [rw.rect(-60, rw.length + 60, -rw.width / 2 - extra_m, rw.width / 2 + extra_m)], RUNWAY_CLASS
        )
    return out


def building_ids(plan: WorldPlan, g: Grid, shrink_m: float = 0.0) -> np.ndarray:
    """int32 raster: building index + 1 inside each footprint (shrunk by ``shrink_m`` on every side), else 0."""
    out = np.zeros(g.shape, np.int32)
    b = plan.buildings
    if len(b) == 0:
        return out
    c, s = np.cos(b.angle), np.sin(b.angle)
    hx = np.maximum(b.sx / 2 - shrink_m, 0.0)
    hy = np.maximum(b.sy / 2 - shrink_m, 0.0)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    ux, uy = local[None, :, 0] * hx[:, None], local[None, :, 1] * hy[:, None]
    corners = np.stack(
        [
            b.cx[:, None] + c[:, None] * ux - s[:, None] * uy,
            b.cy[:, None] + s[:, None] * ux + c[:, None] * uy,
        ],
        -1,
    )
    # only buildings touching the grid
    lo_x, hi_x = g.x0 - g.res, g.x0 + g.res * g.width
    lo_y, hi_y = g.y0 - g.res * g.height, g.y0 + g.res
    touch = (corners[..., 0].max(1) > lo_x) & (corners[..., 0].min(1) < hi_x)
    touch &= (corners[..., 1].max(1) > lo_y) & (corners[..., 1].min(1) < hi_y) & (hx > 0) & (hy > 0)
    for k in np.nonzero(touch)[0]:
        g.fill_polygons(out, [corners[k]], float(k + 1))
    return out


def building_local(
    plan: WorldPlan, ids: np.ndarray, g: Grid
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For building pixels: (flat pixel index, building index, u along the axis, v across it) in metres."""
    flat = np.flatnonzero(ids)
    k = ids.ravel()[flat] - 1
    rows, cols = np.divmod(flat, g.width)
    x, y = g.x0 + g.res * cols, g.y0 - g.res * rows
    b = plan.buildings
    dx, dy = x - b.cx[k], y - b.cy[k]
    c, s = np.cos(b.angle[k]), np.sin(b.angle[k])
    return flat, k, c * dx + s * dy, -s * dx + c * dy


def roof_height(plan: WorldPlan, k: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Roof height above the base at across-axis offset ``v`` (gable profile for ridged roofs)."""
    b = plan.buildings
    frac = np.clip(1.0 - np.abs(v) / np.maximum(b.sy[k] / 2, 1e-6), 0.0, 1.0)
    return b.height[k] + b.ridge[k] * frac


def polygons(g: Grid, polys: list[np.ndarray]) -> np.ndarray:
    out = np.zeros(g.shape, np.uint8)
    g.fill_polygons(out, polys, 1)
    return out.astype(bool)


def town_weight(plan: WorldPlan, g: Grid) -> np.ndarray:
    """1 inside the (noisy-edged) town discs, falling to 0 just outside; float32."""
    out = np.zeros(g.shape, np.float32)
    if not plan.towns:
        return out
    xs, ys = g.xs[None, :], g.ys[:, None]
    wobble = plan.detail_noise.grid(g) * 40.0
    for t in plan.towns:
        r = np.sqrt((xs - t.cx) ** 2 + (ys - t.cy) ** 2, dtype=np.float32) + wobble
        out = np.maximum(out, np.clip((t.radius * 1.02 - r) / 25.0, 0.0, 1.0))
    return out


def forest_field(plan: WorldPlan, g: Grid) -> np.ndarray:
    """Forest membership field (> 0 = forest before exclusions), ragged at the edges."""
    f = plan.forest_noise.grid(g)
    return f - np.float32(forest_threshold(plan))


def forest_threshold(plan: WorldPlan) -> float:
    """The fBm level above which a fraction ``spec.forest`` of a fixed coarse lattice is forest."""
    ext = plan.extent
    gx, gy = np.meshgrid(np.linspace(ext.x_min, ext.x_max, 96), np.linspace(ext.y_min, ext.y_max, 96))
    vals = plan.forest_noise.points(gx, gy)
    return float(np.quantile(vals, 1.0 - np.clip(plan.spec.forest, 0.0, 1.0)))


@dataclass
class Parcels:
    """Field parcels: integer key per pixel, in-parcel coordinates (u along strips, v across, m), the
    distance to the parcel edge (m) and the zone's orientation."""

    key: np.ndarray
    u: np.ndarray
    v: np.ndarray
    edge: np.ndarray
    zone: np.ndarray


def parcels(plan: WorldPlan, x: np.ndarray, y: np.ndarray) -> Parcels:
    """Rectangular field strips of random widths and lengths, per zone (nearest zone seed), at ENU points.

    Strip boundaries, parcel lengths and offsets come from small per-(zone, strip) tables, so the
    per-pixel cost is a few gathers.
    """
    zones = plan.field_zones
    x, y = np.asarray(x, np.float32), np.asarray(y, np.float32)
    zone = np.zeros(x.shape, np.int64)
    best = np.full(x.shape, np.float32(np.inf))
    for k, (zx, zy) in enumerate(zones[:, :2].astype(np.float32)):
        d2 = (x - zx) ** 2 + (y - zy) ** 2
        closer = d2 < best
        best = np.where(closer, d2, best)
        zone[closer] = k
    c = np.cos(zones[:, 2]).astype(np.float32)[zone]
    s = np.sin(zones[:, 2]).astype(np.float32)[zone]
    u, v = c * x + s * y, -s * x + c * y
    mean_w_z = (0.5 * (zones[:, 3] + zones[:, 4])).astype(np.float32)
    ext = plan.extent
    reach = np.hypot(ext.x_max - ext.x_min, ext.y_max - ext.y_min) + 2 * np.abs(zones[:, :2]).max()
    n = int(np.ceil(reach / mean_w_z.min())) + 3
    ks = np.arange(-n, n + 2)
    zz = np.arange(len(zones))[:, None]
    jit = (0.35 * (hash01(ks[None, :], zz, seed=plan.seed + 11) - 0.5)).astype(np.float32)  # [z, strips]
    length_t = (mean_w_z[:, None] * (1.5 + 3.0 * hash01(ks[None, :], zz, seed=plan.seed + 12))).astype(
        np.float32
    )
    shift_t = (length_t * hash01(ks[None, :], zz, seed=plan.seed + 13)).astype(np.float32)
    mean_w = mean_w_z[zone]
    T = jit.shape[1]
    jit, length_t, shift_t = jit.ravel(), length_t.ravel(), shift_t.ravel()
    base = zone * T + n
    strip = np.floor(v / mean_w).astype(np.int64)
    lo = (strip + jit[base + strip]) * mean_w
    hi = (strip + 1 + jit[base + strip + 1]) * mean_w
    strip = strip - (v < lo) + (v >= hi)
    idx = base + strip
    lo = (strip + jit[idx]) * mean_w
    hi = (strip + 1 + jit[idx + 1]) * mean_w
    length = length_t[idx]
    shift = shift_t[idx]
    cell = np.floor((u + shift) / length).astype(np.int64)
    u0 = cell * length - shift
    edge = np.minimum(np.minimum(v - lo, hi - v), np.minimum(u - u0, u0 + length - u))
    key = (zone.astype(np.int64) * 1_000_003 + strip) * 1_000_003 + cell
    return Parcels(
        key, (u - u0).astype(np.float32), (v - lo).astype(np.float32), edge.astype(np.float32), zone
    )
