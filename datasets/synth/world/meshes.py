"""Buildings as true-3D textured boxes (flat or gabled) in one mesh, with a texture atlas.

The atlas holds, per building, the orthophoto's own roof (a rotated crop, so the mesh roof and the
draped map agree pixel for pixel) packed on shelves, and below them a strip of facade textures
(windows per 3 m floor over plaster, brick, concrete, glass; corrugated cladding for halls). The
night atlas is the same layout with lit windows (and dark walls, roofs as the emission map). Walls
map to the bottom-left of their facade tile, so floors line up with the ground whatever the size.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .grid import Grid
from .plan import ROOF_GABLE, ROOF_INDUSTRIAL, WorldPlan

FACADE_STYLES = 8


@dataclass(frozen=True)
class MeshConfig:
    roof_lift_m: float = 0.15  # mesh roofs sit this far above the burned DSM roofs (depth-test margin)
    atlas_width: int = 4096
    facade_res_m: float = 0.25
    facade_size_m: tuple[float, float] = (96.0, 96.0)  # longest wall, tallest building drawn unscaled
    lit_windows: float = 0.35  # share of windows lit at night


@dataclass
class BuildingMeshes:
    """Arrays for two `uavloc.map.TexturedMesh` (day, night) sharing geometry."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    texture_day: np.ndarray
    texture_night: np.ndarray


def _facades(rng: np.random.Generator, cfg: MeshConfig, lit: bool, seed_windows: int) -> list[np.ndarray]:
    """Facade textures (uint8 RGB), one per style; the last one is industrial cladding."""
    res = cfg.facade_res_m
    W, H = int(cfg.facade_size_m[0] / res), int(cfg.facade_size_m[1] / res)
    x = (np.arange(W) + 0.5) * res
    z = (H - np.arange(H) - 0.5) * res  # height above the ground, row 0 at the top
    X, Z = np.meshgrid(x, z)
    walls = [(0.82, 0.78, 0.70), (0.62, 0.33, 0.25), (0.62, 0.62, 0.60), (0.30, 0.38, 0.45),
             (0.88, 0.86, 0.80), (0.70, 0.60, 0.46), (0.48, 0.47, 0.45)]  # fmt: skip
    out = []
    wrng = np.random.default_rng(seed_windows)
    for s in range(FACADE_STYLES):
        if s == FACADE_STYLES - 1:  # industrial: vertical corrugation, a band of strip windows
            base = np.float32([0.70, 0.71, 0.72])
            img = base * (0.9 + 0.1 * np.sign(np.sin(2 * np.pi * X / 0.8)))[..., None]
            band = (Z > 4.5) & (Z < 5.5)
            img = np.where(band[..., None], np.float32([0.25, 0.3, 0.34]), img)
            if lit:  # a few lit stretches of the strip windows, not a glowing outline
                seg = wrng.uniform(size=int(X.max() / 6.0) + 2)[(X / 6.0).astype(np.int64)] < 0.3
                img = np.where((band & seg)[..., None], np.float32([0.9, 0.85, 0.6]) * 0.35, np.float32(0.0))
            out.append(np.clip(img * 255, 0, 255).astype(np.uint8))
            continue
        wall = np.float32(walls[s])
        floor_h = rng.uniform(2.9, 3.4)
        spacing = rng.uniform(2.4, 3.6)
        win_w, win_h = spacing * rng.uniform(0.4, 0.65), floor_h * rng.uniform(0.4, 0.6)
        glass = s == 3
        fz = np.mod(Z - 1.0, floor_h) - floor_h / 2
        fx = np.mod(X, spacing) - spacing / 2
        window = (np.abs(fz) < win_h / 2) & (np.abs(fx) < win_w / 2) & (Z > 1.0)
        if glass:
            window = (np.abs(fz) < floor_h * 0.42) & (Z > 0.5)
        img = wall * (1.0 + 0.04 * rng.standard_normal(X.shape).astype(np.float32))[..., None]
        img = np.where(window[..., None], np.float32([0.16, 0.19, 0.24]), img)
        if lit:
            cell = np.floor((Z - 1.0) / floor_h) * 1000 + np.floor(X / spacing)
            on = wrng.uniform(size=int(cell.max()) + 2)[cell.astype(np.int64)] < cfg.lit_windows
            warm = np.float32([1.0, 0.82, 0.55])
            img = np.where((window & on)[..., None], warm * 0.9, np.float32(0.0))
        out.append(np.clip(img * 255, 0, 255).astype(np.uint8))
    return out


def _roof_tiles(plan: WorldPlan, ortho: np.ndarray, og: Grid) -> tuple[list[np.ndarray], float]:
    """Per building the orthophoto crop of its roof, axis-aligned in the building frame, 1 px margin."""
    b = plan.buildings
    res = og.res
    tiles = []
    for k in range(len(b)):
        w = int(np.ceil(b.sx[k] / res)) + 2
        h = int(np.ceil(b.sy[k] / res)) + 2
        c, s = np.cos(b.angle[k]), np.sin(b.angle[k])
        # tile pixel (j, i) centre <- local u = -w*res/2 + (j + 0.5) res, v = h*res/2 - (i + 0.5) res
        # ortho pixel (col, row) = ((x - x0) / res, (y0 - y) / res) with x = cx + c u - s v, y = cy + s u + c v
        A = np.array([[c, s], [-s, c]])  # d(col, row) / d(j, i) in pixels (res cancels)
        u0, v0 = -w * res / 2 + 0.5 * res, h * res / 2 - 0.5 * res
        x00 = b.cx[k] + c * u0 - s * v0
        y00 = b.cy[k] + s * u0 + c * v0
        t = np.array([(x00 - og.x0) / res, (og.y0 - y00) / res])
        M = np.hstack([A, t[:, None]]).astype(np.float64)
        tiles.append(
            cv2.warpAffine(
                ortho, M, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT
            )
        )
    return tiles, res


def _pack(sizes: list[tuple[int, int]], width: int) -> tuple[np.ndarray, int]:
    """Shelf packing of (w, h) rectangles, tallest first -> offsets ``[n, 2]`` (x, y) and the used height."""
    order = sorted(range(len(sizes)), key=lambda i: -sizes[i][1])
    off = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = 0
    for i in order:
        w, h = sizes[i]
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        off[i] = (x, y)
        x += w
        shelf = max(shelf, h)
    return off, y + shelf


def build_meshes(
    plan: WorldPlan,
    bases: np.ndarray,
    ortho: np.ndarray,
    night: np.ndarray,
    og: Grid,
    cfg: MeshConfig = MeshConfig(),
) -> BuildingMeshes | None:
    """All buildings of the plan as one mesh (None when there are none)."""
    b = plan.buildings
    n = len(b)
    if n == 0:
        return None
    rng = np.random.default_rng([plan.seed, 71])
    fac_day = _facades(np.random.default_rng([plan.seed, 72]), cfg, False, plan.seed)
    fac_night = _facades(np.random.default_rng([plan.seed, 72]), cfg, True, plan.seed)
    tiles_d, res = _roof_tiles(plan, ortho, og)
    tiles_n, _ = _roof_tiles(plan, night, og)
    width = max(cfg.atlas_width, sum(f.shape[1] for f in fac_day))
    off, used = _pack([(t.shape[1], t.shape[0]) for t in tiles_d], width)
    fh, fw = fac_day[0].shape[:2]
    H = used + fh
    atlas_d = np.zeros((H, width, 3), np.uint8)
    atlas_n = np.zeros((H, width, 3), np.uint8)
    for k in range(n):
        x, y = off[k]
        h, w = tiles_d[k].shape[:2]
        atlas_d[y : y + h, x : x + w] = tiles_d[k]
        atlas_n[y : y + h, x : x + w] = tiles_n[k]
    for s in range(FACADE_STYLES):
        atlas_d[used:, s * fw : (s + 1) * fw] = fac_day[s]
        atlas_n[used:, s * fw : (s + 1) * fw] = fac_night[s]

    style = np.where(b.roof == ROOF_INDUSTRIAL, FACADE_STYLES - 1, rng.integers(0, FACADE_STYLES - 1, n))
    hx, hy = b.sx / 2, b.sy / 2
    c, s = np.cos(b.angle), np.sin(b.angle)
    z0 = bases
    z1 = bases + b.height + cfg.roof_lift_m
    zr = z1 + b.ridge
    gable = (b.roof == ROOF_GABLE) & (b.ridge > 0)

    def world(u, v):
        return np.stack([b.cx + c * u - s * v, b.cy + s * u + c * v], -1)

    def roof_uv(u, v):  # local (u, v) -> atlas uv through the building's roof tile
        tw = np.ceil(b.sx / res) + 2
        th = np.ceil(b.sy / res) + 2
        px = off[:, 0] + (u + tw * res / 2) / res
        py = off[:, 1] + (th * res / 2 - v) / res
        return np.stack([px / width, py / H], -1)

    verts, uvs, faces = [], [], []
    count = 0

    def add(vq: np.ndarray, uq: np.ndarray, tris: list[tuple[int, int, int]], mask: np.ndarray) -> None:
        """Add per-building polygons: vq ``[n, m, 3]``, uq ``[n, m, 2]``, local triangle indices."""
        nonlocal count
        vq, uq = vq[mask], uq[mask]
        if len(vq) == 0:
            return
        m = vq.shape[1]
        base = count + np.arange(len(vq))[:, None, None] * m
        faces.append((base + np.array(tris)[None]).reshape(-1, 3))
        verts.append(vq.reshape(-1, 3))
        uvs.append(uq.reshape(-1, 2))
        count += len(vq) * m

    corners_u = np.stack([-hx, hx, hx, -hx], 1)
    corners_v = np.stack([-hy, -hy, hy, hy], 1)
    # flat roofs
    xy = np.stack([world(corners_u[:, i], corners_v[:, i]) for i in range(4)], 1)
    roof = np.concatenate([xy, np.repeat(z1[:, None, None], 4, 1)], -1)
    ruv = np.stack([roof_uv(corners_u[:, i], corners_v[:, i]) for i in range(4)], 1)
    add(roof, ruv, [(0, 1, 2), (0, 2, 3)], ~gable)
    # gable slopes: eave edge at v = -hy / +hy, ridge at v = 0
    for sign in (-1, 1):
        uu = np.stack([-hx, hx, hx, -hx], 1)
        vv = np.stack([sign * hy, sign * hy, 0 * hy, 0 * hy], 1)
        zz = np.stack([z1, z1, zr, zr], 1)
        p = np.stack([world(uu[:, i], vv[:, i]) for i in range(4)], 1)
        q = np.concatenate([p, zz[..., None]], -1)
        quv = np.stack([roof_uv(uu[:, i], vv[:, i]) for i in range(4)], 1)
        tris = [(0, 1, 2), (0, 2, 3)] if sign < 0 else [(0, 2, 1), (0, 3, 2)]
        add(q, quv, tris, gable)
    # walls: 4 quads from the base to the eave, facade uv from the bottom-left of the style tile
    for i in range(4):
        j = (i + 1) % 4
        pa = world(corners_u[:, i], corners_v[:, i])
        pb = world(corners_u[:, j], corners_v[:, j])
        L = np.linalg.norm(pb - pa, axis=1)
        q = np.stack(
            [np.concatenate([pa, z0[:, None]], 1), np.concatenate([pb, z0[:, None]], 1),
             np.concatenate([pb, z1[:, None]], 1), np.concatenate([pa, z1[:, None]], 1)], 1,
        )  # fmt: skip
        hgt = z1 - z0
        fx0 = style * fw
        u_a = fx0 / width
        u_b = (fx0 + np.minimum(L / cfg.facade_res_m, fw)) / width
        v_bot = (used + fh) / H
        v_top = (used + fh - np.minimum(hgt / cfg.facade_res_m, fh)) / H
        quv = np.stack(
            [np.stack([u_a, np.full(n, v_bot)], 1), np.stack([u_b, np.full(n, v_bot)], 1),
             np.stack([u_b, v_top], 1), np.stack([u_a, v_top], 1)], 1,
        )  # fmt: skip
        add(q, quv, [(0, 1, 2), (0, 2, 3)], np.ones(n, bool))
    # gable end triangles at u = -hx (corners 3 -> 0) and u = +hx (corners 1 -> 2)
    for ia, ib, sign in ((3, 0, -1), (1, 2, 1)):
        pa = world(corners_u[:, ia], corners_v[:, ia])
        pb = world(corners_u[:, ib], corners_v[:, ib])
        top = world(sign * hx, 0 * hy)
        q = np.stack(
            [np.concatenate([pa, z1[:, None]], 1), np.concatenate([pb, z1[:, None]], 1),
             np.concatenate([top, zr[:, None]], 1)], 1,
        )  # fmt: skip
        fx0 = style * fw
        v_e = (used + fh - np.minimum((z1 - z0) / cfg.facade_res_m, fh)) / H
        v_r = (used + fh - np.minimum((zr - z0) / cfg.facade_res_m, fh)) / H
        quv = np.stack(
            [np.stack([fx0 / width, v_e], 1), np.stack([(fx0 + b.sy / cfg.facade_res_m) / width, v_e], 1),
             np.stack([(fx0 + 0.5 * b.sy / cfg.facade_res_m) / width, v_r], 1)], 1,
        )  # fmt: skip
        add(q, quv, [(0, 1, 2)], gable)
    return BuildingMeshes(
        vertices=np.concatenate(verts).astype(np.float64),
        faces=np.concatenate(faces).astype(np.int64),
        uv=np.clip(np.concatenate(uvs), 0.0, 1.0),
        texture_day=atlas_d,
        texture_night=atlas_n,
    )
