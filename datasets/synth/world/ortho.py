"""The orthophoto (daylight albedo with baked sun shading and shadows) and its night emission twin.

Built in horizontal bands with a margin (shadows, glows and distance fields reach across band
edges), so memory stays bounded for 4096^2+ images and every band is a pure function of the plan:
field colours with crop rows and tramlines, pastures, forest crowns shaded as domes, rivers with
banks, asphalt with lane markings and dashes, parking lots with cars, yards and aprons, runway
markings, roofs (gable slopes shaded by the sun, solar panels, flat roofs with rooftop units,
corrugated halls with skylights), hill shading and cast shadows, plus noise at 250 m, 60 m, 8 m and
1.5 m and a per-pixel grain. Display RGB in 0-1 inside, uint8 out.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .grid import Grid
from .layout import (
    RUNWAY_CLASS,
    building_ids,
    building_local,
    forest_field,
    parcels,
    roads,
    roof_height,
    town_weight,
    water,
)
from .markings import (
    Lights,
    Paint,
    kerb_cars,
    lot_frame,
    road_paint,
    runway_lights,
    runway_paint,
    street_lamps,
)
from .noise import FBm, hash01
from .palettes import Palette, palette
from .plan import ROAD_STREET, ROAD_TRACK, ROOF_FLAT, ROOF_GABLE, ROOF_INDUSTRIAL, WorldPlan
from .trees import TreeField

CAR_COLOURS = np.array(
    [(0.92, 0.92, 0.9), (0.08, 0.08, 0.09), (0.62, 0.63, 0.65), (0.35, 0.36, 0.38), (0.60, 0.10, 0.08),
     (0.12, 0.20, 0.45), (0.80, 0.80, 0.78), (0.25, 0.28, 0.22), (0.75, 0.55, 0.15)], np.float32,
)  # fmt: skip


@dataclass(frozen=True)
class OrthoConfig:
    """Orthophoto settings (the sun is the one baked into the reference map)."""

    res_m: float = 0.5
    band_rows: int = 768
    margin_m: float = 64.0
    sun_azimuth_deg: float = 150.0  # compass, from north towards east
    sun_elevation_deg: float = 52.0
    shadow_res_m: float = 1.0
    shadow_max_m: float = 60.0
    shadow_strength: float = 0.48  # fraction of light left in shadow
    hillshade: float = 0.6
    grain: float = 0.012
    night_pool_gain: float = 2.2  # street-lamp light reaching the ground (x albedo)
    workers: int = 1  # processes rendering bands in parallel (results are identical for any count)


@dataclass
class OrthoContext:
    """What every band needs, built once per region."""

    plan: WorldPlan
    trees: TreeField
    ground: np.ndarray  # bare earth on the DSM grid
    ground_grid: Grid
    bases: np.ndarray
    pal: Palette
    paint: Paint
    runway: Paint | None
    lamps: Lights
    rw_lights: Lights | None
    mid: FBm
    fine: FBm
    cfg: OrthoConfig
    kerb: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def sun(self) -> np.ndarray:
        az, el = np.radians(self.cfg.sun_azimuth_deg), np.radians(self.cfg.sun_elevation_deg)
        return np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)], np.float32)


def make_context(
    plan: WorldPlan,
    trees: TreeField,
    ground: np.ndarray,
    ground_grid: Grid,
    bases: np.ndarray,
    cfg: OrthoConfig,
) -> OrthoContext:
    s_mid, s_fine = np.random.SeedSequence([plan.seed, 7, 7]).spawn(2)
    rw = plan.runway
    return OrthoContext(
        plan=plan,
        trees=trees,
        ground=ground,
        ground_grid=ground_grid,
        bases=bases,
        pal=palette(plan.spec.palette),
        paint=road_paint(plan),
        runway=runway_paint(rw) if rw is not None else None,
        lamps=street_lamps(plan),
        rw_lights=runway_lights(rw) if rw is not None else None,
        mid=FBm(s_mid, 9.0, plan.extent, octaves=3, gain=0.55, min_cell_factor=1.2),
        fine=FBm(s_fine, 2.0, plan.extent, octaves=2, gain=0.6, min_cell_factor=1.0),
        cfg=cfg,
        kerb=kerb_cars(plan),
    )


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a + (b - a) * t[..., None]


def _coverage_lines(g: Grid, lines: list[tuple[np.ndarray, float]], polys: list[np.ndarray]) -> np.ndarray:
    """Anti-aliased paint coverage (0-1) of thin lines (width may be below a pixel) and polygons."""
    img = np.zeros(g.shape, np.uint8)
    for xy, w in lines:
        thick = max(1, int(round(w / g.res)))
        value = int(round(255 * min(1.0, w / g.res))) if thick == 1 else 255
        cv2.polylines(
            img, [np.round(g.to_pixel(xy) * 16).astype(np.int32)], False, value, thick, cv2.LINE_AA, 4
        )
    if polys:
        cv2.fillPoly(img, [np.round(g.to_pixel(p) * 16).astype(np.int32) for p in polys], 255, cv2.LINE_AA, 4)
    return img.astype(np.float32) / 255.0


def _in_band(xy: np.ndarray, g: Grid, pad: float) -> bool:
    if len(xy) == 0:
        return False
    y_hi, y_lo = g.y0 + g.res / 2 + pad, g.y0 - g.res * (g.height - 0.5) - pad
    return bool(np.any((xy[:, 1] < y_hi) & (xy[:, 1] > y_lo)))


def _fields(ctx: OrthoContext, x: np.ndarray, y: np.ndarray, nz: dict[str, np.ndarray]) -> np.ndarray:
    """Open land at ENU points: field strips with crop colours, rows, tramlines and grass margins; pastures."""
    pal, seed = ctx.pal, ctx.plan.seed
    pc = parcels(ctx.plan, x, y)
    keys, inv = np.unique(pc.key, return_inverse=True)
    per = np.stack([hash01(keys, seed=seed + 21 + i) for i in range(6)]).astype(np.float32)[:, inv]
    crops = np.asarray(pal.crops, np.float32)
    ci = (per[0] * len(crops)).astype(np.int64)
    col = crops[ci] * (0.92 + 0.16 * per[1])[:, None]
    pasture = ci < 2
    coord = np.where(per[2] < 0.5, pc.v, pc.u)
    spacing = 1.6 + 2.6 * per[3]
    amp = np.where(pasture, np.float32(0.015), 0.05 + 0.09 * per[4])
    rows = np.cos(np.float32(2 * np.pi) * coord / spacing)
    tram = 18.0 + 6.0 * per[5]
    m = np.abs(np.mod(coord, tram) - tram / 2)
    tramline = np.exp(-(((m - 0.9) / 0.3) ** 2)) * ~pasture
    mow = np.cos(np.float32(2 * np.pi / 7.0) * coord) * np.float32(0.035) * pasture
    shade = 1.0 + amp * rows + mow + 0.11 * nz["c"] + 0.07 * nz["d"] + np.where(pasture, 0.10, 0.05) * nz["m"]
    shade += 0.04 * nz["f"]
    col = col * shade[:, None]
    col = col + (col * -0.28 + pal.array("soil") * 0.18) * tramline[:, None]
    grass = pal.array("grass") * (0.95 + 0.12 * nz["f"] + 0.06 * nz["m"])[:, None]
    col = np.where((pc.edge < 1.3)[:, None], grass, col)
    col = np.where((pc.edge < 0.35)[:, None], col * 0.78, col)
    return col.astype(np.float32)


def _roofs(ctx: OrthoContext, img: np.ndarray, g: Grid, ids: np.ndarray, fn: np.ndarray) -> None:
    plan, sun = ctx.plan, ctx.sun
    flat, k, u, v = building_local(plan, ids, g)
    if len(flat) == 0:
        return
    b = plan.buildings
    base = b.color[k].astype(np.float32)
    style = b.roof[k]
    hx, hy = b.sx[k] / 2, b.sy[k] / 2
    f = fn.ravel()[flat]
    shade = np.ones(len(flat), np.float32)
    # gable slopes: normal tilted across the ridge, lit by the sun
    gable = style == ROOF_GABLE
    side = np.where(v >= 0, 1.0, -1.0)
    tanp = b.ridge[k] / np.maximum(hy, 1e-6)
    ev = np.stack([-np.sin(b.angle[k]), np.cos(b.angle[k])], -1) * side[:, None]
    n = np.concatenate([ev * tanp[:, None], np.ones((len(flat), 1))], -1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    lit = np.clip(n @ sun.astype(np.float64), 0, 1)
    shade = np.where(gable, 0.45 + 0.75 * lit, shade)
    shade = np.where(gable & (np.abs(v) < 0.3), shade * 1.12, shade)
    shade = np.where(gable & (np.abs(v) > hy - 0.35), shade * 0.78, shade)
    shade = np.where(gable & (np.abs(u) > hx - 0.3), shade * 0.85, shade)
    col = base * shade[:, None].astype(np.float32)
    hk = hash01(k, seed=plan.seed + 31)
    sunny_side = np.sign(-np.sin(b.angle[k]) * sun[0] + np.cos(b.angle[k]) * sun[1] + 1e-9)
    solar = gable & (hk < 0.18) & (side == sunny_side)
    solar &= (np.abs(u) < hx - 1.2) & (np.abs(v) > 0.8) & (np.abs(v) < hy - 0.9)
    cells = np.abs(np.mod(u, 1.7) - 0.85) > 0.72
    panel = np.where(cells[:, None], np.float32([0.25, 0.27, 0.32]), np.float32([0.07, 0.09, 0.16]))
    col = np.where(solar[:, None], panel, col)
    # flat roofs: gravel, parapet, rooftop units on a 5 m lattice
    flatr = style == ROOF_FLAT
    parapet = (np.abs(u) > hx - 0.6) | (np.abs(v) > hy - 0.6)
    iu, iv = np.floor(u / 5.0), np.floor(v / 5.0)
    hu = hash01(k, iu, iv, seed=plan.seed + 32)
    du, dv = np.mod(u, 5.0) - 2.5, np.mod(v, 5.0) - 2.5
    size = 0.7 + 0.6 * hash01(k, iu, iv, seed=plan.seed + 33)
    unit = (hu < 0.22) & (np.abs(du) < size) & (np.abs(dv) < size * 0.8) & ~parapet
    unit_edge = unit & ((du * sun[0] + dv * sun[1]) < -0.6 * size)
    gravel = base * (1.0 + 0.1 * f)[:, None]
    gravel = np.where(parapet[:, None], base * 1.22, gravel)
    gravel = np.where(unit[:, None], np.float32([0.78, 0.78, 0.76]), gravel)
    gravel = np.where(unit_edge[:, None], np.float32([0.45, 0.45, 0.44]), gravel)
    green = (hash01(k, seed=plan.seed + 34) < 0.06) & ~parapet
    gravel = np.where(green[:, None], ctx.pal.array("lawn") * (0.9 + 0.2 * f)[:, None], gravel)
    col = np.where(flatr[:, None], gravel, col)
    # industrial halls: corrugated metal bands and skylight rows
    ind = style == ROOF_INDUSTRIAL
    corr = 0.93 + 0.07 * np.sign(np.sin(2 * np.pi * v / 2.0))
    sky = np.abs(np.mod(u, 9.0) - 4.5) < 0.9
    metal = base * corr[:, None] * (1.0 + 0.05 * f)[:, None]
    metal = np.where(sky[:, None] & (np.abs(v) < hy - 2.0)[:, None], np.float32([0.33, 0.38, 0.43]), metal)
    metal = np.where(parapet[:, None], base * 1.15, metal)
    col = np.where(ind[:, None], metal, col)
    img.reshape(-1, 3)[flat] = col.astype(np.float32)


def _gardens(ctx: OrthoContext, x: np.ndarray, y: np.ndarray, lawn: np.ndarray) -> np.ndarray:
    """Town gardens: lots behind the street grid, each with its own lawn tone, some dry, hedges on lot
    lines, and the odd patio or pool."""
    plan, pal = ctx.plan, ctx.pal
    out = lawn.copy()
    towns = [t for t in plan.towns if t.lines_u is not None]
    if not towns:
        return out
    d2 = np.stack([(x - t.cx) ** 2 + (y - t.cy) ** 2 for t in towns])
    near = np.argmin(d2, axis=0)
    lot_w = np.float32(17.0)
    hedge_col = np.asarray(pal.forest[0], np.float32) * 1.1
    for ti, t in enumerate(towns):
        sel = np.flatnonzero(near == ti)
        if len(sel) == 0:
            continue
        c, s = np.cos(t.angle), np.sin(t.angle)
        dx, dy = x[sel] - t.cx, y[sel] - t.cy
        u, v = c * dx + s * dy, -s * dx + c * dy
        iu = np.clip(np.searchsorted(t.lines_u, u) - 1, 0, len(t.lines_u) - 2)
        iv = np.clip(np.searchsorted(t.lines_v, v) - 1, 0, len(t.lines_v) - 2)
        u0, u1, v0, v1 = t.lines_u[iu], t.lines_u[iu + 1], t.lines_v[iv], t.lines_v[iv + 1]
        long_u = (u1 - u0) >= (v1 - v0)
        along = np.where(long_u, u - u0, v - v0)
        across = np.where(long_u, v - v0, u - u0)
        depth = np.where(long_u, v1 - v0, u1 - u0)
        lot = np.floor(along / lot_w)
        back = across > depth / 2
        h = [hash01(ti, iu, iv, lot, back, seed=plan.seed + 90 + k) for k in range(5)]
        col = out[sel] * (0.84 + 0.32 * h[0]).astype(np.float32)[:, None]
        dry = h[1] < 0.12
        col = np.where(dry[:, None], col * 0.6 + pal.array("dirt") * 0.45, col)
        frac = np.mod(along, lot_w)
        rel = np.abs(across - depth / 2)  # distance from the back fence
        hedge = ((frac < 0.7) & (h[2] < 0.5)) | ((rel < 0.35) & (h[2] < 0.35))
        col = np.where(hedge[:, None], hedge_col * (0.8 + 0.3 * h[3]).astype(np.float32)[:, None], col)
        pool = (h[4] < 0.08) & (np.abs(frac - lot_w / 2) < 1.8) & (np.abs(rel - 5.0) < 3.5)
        col = np.where(pool[:, None], np.float32([0.22, 0.58, 0.72]), col)
        patio = (h[3] < 0.3) & (np.abs(frac - lot_w / 2 - 3.0) < 2.5) & (np.abs(rel - 10.0) < 2.0)
        col = np.where((patio & ~pool)[:, None], pal.array("paving") * 1.1, col)
        out[sel] = col
    return out


def _kerb_cars(ctx: OrthoContext, img: np.ndarray, g: Grid) -> None:
    """Parked cars along the street kerbs: a body and a lighter roof, oriented with the street."""
    if ctx.kerb is None or len(ctx.kerb[0]) == 0:
        return
    centres, dirs, keys = ctx.kerb
    y_hi, y_lo = g.y0 + 5, g.y0 - g.res * g.height - 5
    for p, d, k in zip(*(a[(centres[:, 1] < y_hi) & (centres[:, 1] > y_lo)] for a in (centres, dirs, keys))):
        n = np.array([-d[1], d[0]])
        colour = CAR_COLOURS[int(k) % len(CAR_COLOURS)]
        for L, W, shade in ((2.15, 0.9, 1.0), (1.0, 0.7, 0.85 if colour.mean() > 0.5 else 1.6)):
            quad = np.stack([p + L * d + W * n, p + L * d - W * n, p - L * d - W * n, p - L * d + W * n])
            pts = np.round(g.to_pixel(quad) * 16).astype(np.int32)
            cv2.fillPoly(img, [pts], tuple(float(c) for c in np.clip(colour * shade, 0, 1)), cv2.LINE_AA, 4)


def _parking(ctx: OrthoContext, img: np.ndarray, g: Grid, X: np.ndarray, Y: np.ndarray) -> None:
    """Asphalt lots with parked cars in 5 m x 2.5 m stalls (70 % occupied)."""
    for li, lot in enumerate(ctx.plan.parking):
        if not _in_band(lot, g, 10):
            continue
        mask = np.zeros(g.shape, np.uint8)
        g.fill_polygons(mask, [lot], 1)
        rr, cc = np.nonzero(mask)
        if len(rr) == 0:
            continue
        o, ea, eb, la, lb = lot_frame(lot)
        px, py = X[0, cc] - o[0], Y[rr, 0] - o[1]
        s = px * ea[0] + py * ea[1]
        t = px * eb[0] + py * eb[1]
        col = np.broadcast_to(ctx.pal.array("asphalt") * 1.05, (len(rr), 3)).copy()
        block = np.floor((t - 2.0) / 16.0)
        tt = np.mod(t - 2.0, 16.0)
        row = np.where(tt < 5.0, 0, np.where(tt > 11.0, 1, -1))
        stall = np.floor((s - 2.0) / 2.5)
        ss = np.mod(s - 2.0, 2.5) - 1.25
        tc = np.where(row == 0, tt - 2.5, tt - 13.5)
        inside = (row >= 0) & (s > 2.0) & (s < la - 2.0) & (t > 2.0) & (block * 16 + 18 < lb)
        occupied = hash01(li, block, row, stall, seed=ctx.plan.seed + 41) < 0.7
        car = inside & occupied & (np.abs(ss) < 0.9) & (np.abs(tc) < 2.15)
        ci = (hash01(li, block, row, stall, seed=ctx.plan.seed + 42) * len(CAR_COLOURS)).astype(np.int64)
        body = CAR_COLOURS[ci]
        glass = (np.abs(tc) > 0.5) & (np.abs(tc) < 1.1) & (np.abs(ss) < 0.75)
        body = np.where(glass[:, None], body * 0.25 + 0.05, body)
        col = np.where(car[:, None], body, col)
        img[rr, cc] = col


def _shadows(ctx: OrthoContext, height: np.ndarray, g: Grid) -> np.ndarray:
    """Light factor (shadow_strength in shadow, 1 in sun) from above-ground heights, ray-marched towards the sun."""
    cfg = ctx.cfg
    f = max(1, int(round(cfg.shadow_res_m / g.res)))
    H, W = height.shape
    Hc, Wc = -(-H // f), -(-W // f)
    pad = np.zeros((Hc * f, Wc * f), np.float32)
    pad[:H, :W] = height
    hc = pad.reshape(Hc, f, Wc, f).max(axis=(1, 3))
    res = g.res * f
    az, el = np.radians(cfg.sun_azimuth_deg), np.radians(cfg.sun_elevation_deg)
    dx, dy = np.sin(az), -np.cos(az)  # towards the sun in (col, row); rows grow southwards
    rise = np.tan(el) * res
    shadow = np.zeros_like(hc, dtype=bool)
    for s in range(1, int(cfg.shadow_max_m / res) + 1):
        oc, orow = int(round(s * dx)), int(round(s * dy))
        src = hc[max(0, orow) : Hc + min(0, orow), max(0, oc) : Wc + min(0, oc)]
        dst = (slice(max(0, -orow), Hc + min(0, -orow)), slice(max(0, -oc), Wc + min(0, -oc)))
        shadow[dst] |= src - hc[dst] > s * rise
    light = np.where(shadow, np.float32(cfg.shadow_strength), np.float32(1.0))
    light = cv2.resize(light, (Wc * f, Hc * f), interpolation=cv2.INTER_LINEAR)[:H, :W]
    return cv2.GaussianBlur(light, (0, 0), 0.6)


def _splat_lights(g: Grid, lights: Lights, core_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(pool, core) RGB rasters of point lights: a Gaussian pool of light on the ground and a bright core."""
    pool = np.zeros((*g.shape, 3), np.float32)
    core = np.zeros((*g.shape, 3), np.float32)
    if len(lights.xy) == 0:
        return pool, core
    cr = np.round(g.to_pixel(lights.xy)).astype(np.int64)
    ok = (cr[:, 0] >= 0) & (cr[:, 0] < g.width) & (cr[:, 1] >= 0) & (cr[:, 1] < g.height)
    if not ok.any():
        return pool, core
    for radius in np.unique(lights.radius[ok]):
        sel = ok & (lights.radius == radius)
        acc = np.zeros((*g.shape, 3), np.float32)
        np.add.at(
            acc, (cr[sel, 1], cr[sel, 0]), (lights.rgb[sel] * lights.power[sel, None]).astype(np.float32)
        )
        sigma = radius / 2.0 / g.res
        blurred = cv2.GaussianBlur(acc, (0, 0), sigma) * np.float32(2 * np.pi * sigma**2 / 4.0)
        pool += blurred
        sc = max(0.6, core_m / g.res)
        core += cv2.GaussianBlur(acc, (0, 0), sc) * np.float32(2 * np.pi * sc**2)
    return pool, core


class _Band:
    """Flat views of one band's rasters, and masked painting onto its image."""

    def __init__(self, g: Grid):
        self.g = g
        self.img = np.zeros((g.height * g.width, 3), np.float32)
        cols = np.arange(g.width, dtype=np.float32)
        rows = np.arange(g.height, dtype=np.float32)
        self.x_cols = np.float32(g.x0) + np.float32(g.res) * cols
        self.y_rows = np.float32(g.y0) - np.float32(g.res) * rows

    def xy(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, c = np.divmod(idx, self.g.width)
        return self.x_cols[c], self.y_rows[r]

    def put(self, mask: np.ndarray, colour, weight: np.ndarray | None = None) -> None:
        """Paint ``colour(idx)`` (an ``[n, 3]`` array function) where ``mask``; blend by ``weight`` if given."""
        idx = np.flatnonzero(mask)
        if len(idx) == 0:
            return
        c = colour(idx)
        if weight is not None:
            w = weight.ravel()[idx][:, None]
            c = self.img[idx] * (1 - w) + c * w
        self.img[idx] = c


def render_band(ctx: OrthoContext, g: Grid, band_seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(day RGB, night emission RGB) float32 ``[H, W, 3]`` of one band grid."""
    plan, pal, cfg = ctx.plan, ctx.pal, ctx.cfg
    B = _Band(g)
    raw = {
        "c": plan.colour_noise.grid(g),
        "d": plan.detail_noise.grid(g),
        "m": ctx.mid.grid(g),
        "f": ctx.fine.grid(g),
    }
    flat_nz = {k: v.ravel() for k, v in raw.items()}

    def nz(idx: np.ndarray) -> dict[str, np.ndarray]:
        return {k: v[idx] for k, v in flat_nz.items()}

    def tex(colour: np.ndarray, idx: np.ndarray, **amp: float) -> np.ndarray:
        """A base colour modulated by the noise layers (amp per layer name)."""
        f = np.ones(len(idx), np.float32)
        for k, a in amp.items():
            f += np.float32(a) * flat_nz[k][idx]
        return colour[None, :] * f[:, None]

    forest = forest_field(plan, g)
    town = town_weight(plan, g)
    wf = water(plan, g)
    rc = roads(plan, g)
    ids = building_ids(plan, g)
    under = np.clip(forest * 25.0, 0.0, 1.0) * (1.0 - town)
    town_w = np.clip(town * 1.5, 0.0, 1.0)
    wet = wf.bank < 0

    # open land first (fields), then the covers that blend over it
    open_land = (town_w < 1) & (under < 1) & ~wet & (rc == 0) & (ids == 0)
    B.put(open_land, lambda i: _fields(ctx, *B.xy(i), nz(i)))
    B.put(under > 0, lambda i: tex(pal.array("understory"), i, m=0.25), under)

    ground = g.resample(ctx.ground, ctx.ground_grid)
    gy, gx = np.gradient(ground, g.res)
    steep = np.clip((np.hypot(gx, gy) - 0.55) * 2.5, 0.0, 1.0)
    B.put(steep > 0, lambda i: tex(pal.array("rock"), i, m=0.15, f=0.08), steep)

    b = plan.buildings
    if len(b):
        is_flat = np.concatenate([[False], b.roof != ROOF_GABLE]).astype(np.uint8)
        r = max(1, int(round(7.0 / g.res)))
        paved = (
            cv2.dilate(is_flat[ids], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
        )
    else:
        paved = np.zeros(g.shape, bool)
    B.put(
        (town_w > 0) & ~paved,
        lambda i: _gardens(ctx, *B.xy(i), tex(pal.array("lawn"), i, m=0.10, f=0.06, d=0.06)),
        town_w,
    )
    B.put((town_w > 0) & paved, lambda i: tex(pal.array("paving"), i, m=0.05, f=0.05), town_w)

    for yi, yard in enumerate(plan.yards):
        if not _in_band(yard, g, 10):
            continue
        m = np.zeros(g.shape, np.uint8)
        g.fill_polygons(m, [yard], 1)
        if plan.runway is not None and yi == len(plan.yards) - 1:  # the apron: concrete slabs with joints

            def apron(i):
                x, y = B.xy(i)
                joint = (np.abs(np.mod(x, 5.0) - 2.5) > 2.35) | (np.abs(np.mod(y, 5.0) - 2.5) > 2.35)
                return tex(pal.array("paving") * 1.12, i, f=0.04) * np.where(joint, 0.82, 1.0)[:, None]

            B.put(m > 0, apron)
        else:
            B.put(m > 0, lambda i: tex(pal.array("dirt"), i, m=0.12, f=0.08))
    img = B.img.reshape(g.height, g.width, 3)
    X = B.x_cols[None, :]
    Y = B.y_rows[:, None]
    _parking(ctx, img, g, np.broadcast_to(X, g.shape), np.broadcast_to(Y, g.shape))

    if plan.rivers:
        depth = np.sqrt(np.clip(-wf.bank / wf.half, 0, 1)).ravel()
        shallow, deep = pal.array("water_shallow"), pal.array("water_deep")
        bank = (wf.bank >= 0) & (wf.bank < 2.5 + 1.5 * raw["m"])
        B.put(bank, lambda i: tex(pal.array("sand"), i, f=0.1))
        B.put(
            wet,
            lambda i: (
                (shallow + (deep - shallow) * depth[i][:, None])
                * (1.0 + 0.06 * flat_nz["d"][i] + 0.05 * flat_nz["m"][i] + 0.03 * flat_nz["f"][i])[:, None]
            ),
        )

    asphalt = pal.array("asphalt")
    carriage = roads(plan, g, extra_m=-3.6, kinds=(ROAD_STREET,)) > 0
    street = rc == 3
    B.put((rc == 2) | (rc == 4), lambda i: tex(asphalt, i, d=0.06, m=0.05, f=0.05))
    B.put(street & carriage, lambda i: tex(asphalt * 1.1, i, d=0.06, m=0.05, f=0.05))
    B.put(street & ~carriage, lambda i: tex(pal.array("paving") * 1.05, i, f=0.05))
    track = rc == 1
    inner = roads(plan, g, extra_m=-3.2, kinds=(ROAD_TRACK,)) > 0
    rut_mix = pal.array("dirt") * 0.4 + pal.array("grass") * 0.6
    B.put(track & ~inner, lambda i: tex(pal.array("dirt"), i, m=0.1, f=0.08))
    B.put(track & inner, lambda i: tex(rut_mix, i, m=0.1, f=0.08))
    runway = rc == RUNWAY_CLASS
    if runway.any():
        rw = plan.runway

        def runway_surface(i):
            x, y = B.xy(i)
            a = (x - rw.x_thr) * rw.axis[0] + (y - rw.y_thr) * rw.axis[1]
            c = (x - rw.x_thr) * rw.normal[0] + (y - rw.y_thr) * rw.normal[1]
            rubber = (((a > 250) & (a < 1000)) | ((a > rw.length - 1000) & (a < rw.length - 250))) & (
                np.abs(c) < 11
            )
            surf = tex(asphalt * 0.9, i, d=0.05, f=0.04)
            return surf * np.where(rubber, 0.7 + 0.12 * flat_nz["f"][i], 1.0)[:, None]

        B.put(runway, runway_surface)
    white = _coverage_lines(g, [(xy, w) for xy, w in ctx.paint.white_lines if _in_band(xy, g, 5)], [])
    if ctx.runway is not None:
        white = np.maximum(
            white, _coverage_lines(g, [], [p for p in ctx.runway.white_polys if _in_band(p, g, 5)])
        )
    yellow = _coverage_lines(g, [(xy, w) for xy, w in ctx.paint.yellow_lines if _in_band(xy, g, 5)], [])
    _kerb_cars(ctx, img, g)
    B.put(white > 0, lambda i: np.broadcast_to(np.float32([0.88, 0.88, 0.86]), (len(i), 3)), white * 0.92)
    B.put(yellow > 0, lambda i: np.broadcast_to(np.float32([0.82, 0.66, 0.12]), (len(i), 3)), yellow * 0.9)

    # trees over everything but roofs
    crowns, flat = ctx.trees.crowns_grid(g)
    has = (crowns.cover > 0) & (ids.ravel()[flat] == 0)
    if has.any():
        ti = crowns.index[has]
        tints = np.asarray(pal.forest, np.float32)
        tcol = tints[(ctx.trees.tint.ravel()[ti] * len(tints)).astype(np.int64)]
        tcol = tcol * (0.85 + 0.3 * ctx.trees.tone.ravel()[ti])[:, None]
        cov = crowns.cover[has]
        nzc = np.sqrt(cov)
        dome = np.stack([crowns.dx[has], crowns.dy[has], nzc], -1)
        dome /= np.maximum(np.linalg.norm(dome, axis=1, keepdims=True), 1e-6)
        lit = np.clip(dome @ ctx.sun, 0.0, 1.0)
        leaf = 1.0 + 0.18 * flat_nz["f"][flat[has]]
        B.img[flat[has]] = tcol * ((0.35 + 0.85 * lit) * leaf * (0.7 + 0.3 * nzc))[:, None]

    _roofs(ctx, img, g, ids, raw["f"])

    # hill shading and cast shadows
    hs = 1.0 + cfg.hillshade * (
        (-gx * ctx.sun[0] + gy * ctx.sun[1] + ctx.sun[2]) / np.sqrt(gx * gx + gy * gy + 1) - ctx.sun[2]
    )
    above = np.zeros(g.height * g.width, np.float32)
    if has.any():
        above[flat[has]] = crowns.height[has] * (0.55 + 0.45 * np.sqrt(crowns.cover[has]))
    fl, k, _, v = building_local(plan, ids, g)
    if len(fl):
        above[fl] = (ctx.bases[k] + roof_height(plan, k, v)).astype(np.float32) - ground.ravel()[fl]
    light = _shadows(ctx, above.reshape(g.shape), g)
    factor = (hs * light)[..., None] * np.where(
        (light < 0.999)[..., None], np.float32([0.92, 0.96, 1.08]), np.float32(1.0)
    )
    img *= factor
    rng = np.random.default_rng([plan.seed, 99, band_seed])
    img += rng.normal(0.0, cfg.grain, img.shape).astype(np.float32)
    np.clip(img, 0.0, 1.0, out=img)

    # night: lamp light pools on the ground (x albedo), lamp cores, lit yards, runway lights
    pool, core = _splat_lights(g, ctx.lamps, 0.6)
    night = img * pool * np.float32(cfg.night_pool_gain) + np.clip(core, 0, 1) * 0.9
    if len(fl):  # light from windows spilling onto the ground around half of the buildings (soft glow)
        lit = ((ids > 0) & (hash01(ids, seed=plan.seed + 61) < 0.5)).astype(np.float32)
        glow = cv2.GaussianBlur(lit, (0, 0), 2.0 / g.res) * (ids == 0)
        night += glow[..., None] * np.float32([0.16, 0.12, 0.07])
    if ctx.rw_lights is not None:
        rp, rcore = _splat_lights(g, ctx.rw_lights, 1.2)
        night += img * rp * 0.5 + np.clip(rcore * 3.0, 0, 1)
    return img, np.clip(night, 0.0, 1.0)


_CTX: OrthoContext | None = None  # the context forked workers render from


def _band_job(args: tuple[int, int, int, int, Grid]) -> tuple[int, int, np.ndarray, np.ndarray]:
    bi, r0, r1, a0, band = args
    d, n = render_band(_CTX, band, bi)
    return (
        r0,
        r1,
        np.round(d[r0 - a0 : r1 - a0] * 255.0).astype(np.uint8),
        np.round(n[r0 - a0 : r1 - a0] * 255.0).astype(np.uint8),
    )


def build_ortho(ctx: OrthoContext, grid: Grid, workers: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The whole orthophoto and emission map, uint8 ``[H, W, 3]`` each, band by band.

    Bands are independent (each a pure function of the plan and its index), so ``workers`` > 1
    renders them in forked processes with byte-identical results.
    """
    global _CTX
    cfg = ctx.cfg
    workers = cfg.workers if workers is None else workers
    day = np.zeros((grid.height, grid.width, 3), np.uint8)
    night = np.zeros_like(day)
    m = int(np.ceil(cfg.margin_m / grid.res))
    jobs = []
    for bi, r0 in enumerate(range(0, grid.height, cfg.band_rows)):
        r1 = min(grid.height, r0 + cfg.band_rows)
        a0, a1 = max(0, r0 - m), min(grid.height, r1 + m)
        jobs.append((bi, r0, r1, a0, Grid(grid.x0, grid.y0 - grid.res * a0, grid.res, grid.width, a1 - a0)))
    _CTX = ctx
    try:
        if workers > 1 and len(jobs) > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=mp.get_context("fork")) as pool:
                results = list(pool.map(_band_job, jobs))
        else:
            results = [_band_job(j) for j in jobs]
    finally:
        _CTX = None
    for r0, r1, d, n in results:
        day[r0:r1] = d
        night[r0:r1] = n
    return day, night
