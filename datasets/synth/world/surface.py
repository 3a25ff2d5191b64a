"""Where trees grow, and the DSM: terrain + tree canopy + buildings burned in.

Buildings are burned into the DSM on their footprint shrunk by one DSM cell, so the height-field's
ramp from roof to ground stays inside the 3D box that the mesh draws (no sloped skirt outside the
walls); height queries within one cell of a wall return the ground. Box roofs sit ``roof_lift_m``
above the burned roof so the mesh always wins the depth test there.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .grid import Grid
from .layout import (
    Water,
    building_ids,
    building_local,
    forest_field,
    parcels,
    polygons,
    roads,
    roof_height,
    town_weight,
)
from .noise import hash01
from .plan import ROAD_MAIN, WorldPlan
from .trees import TreeField


@dataclass(frozen=True)
class TreeDensity:
    """Probability that a tree-lattice cell holds a tree, by land cover."""

    forest: float = 0.97
    forest_edge: float = 0.35
    park: float = 0.35
    garden: float = 0.16
    hedgerow: float = 0.85
    hedgerow_share: float = 0.3  # fraction of field boundaries that carry a hedgerow
    roadside: float = 0.12
    riverbank: float = 0.35
    open_land: float = 0.004
    garden_scale: tuple[float, float] = (0.45, 0.8)  # garden trees are smaller


def _dilate(mask: np.ndarray, metres: float, res: float) -> np.ndarray:
    r = max(1, int(round(metres / res)))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.astype(np.uint8), k).astype(bool)


def place_trees(
    plan: WorldPlan, trees: TreeField, g: Grid, wf: Water, cfg: TreeDensity = TreeDensity()
) -> None:
    """Decide which tree candidates exist from land-cover rasters on ``g`` (the DSM grid)."""
    road_cls = roads(plan, g)
    no_trees = _dilate(road_cls > 0, 2.5, g.res)  # crowns must not overhang the carriageway
    no_trees |= _dilate(building_ids(plan, g) > 0, 5.0, g.res)
    no_trees |= polygons(g, plan.parking + plan.yards)
    no_trees |= wf.bank < 1.0
    road_near = _dilate(road_cls > 0, 4.0, g.res)
    town = town_weight(plan, g)
    forest = forest_field(plan, g)
    main = roads(plan, g, kinds=(ROAD_MAIN,)) > 0
    roadside = _dilate(main, 11.0, g.res) & ~_dilate(main, 6.0, g.res)
    parks = polygons(g, plan.parks)

    dens = np.full(g.shape, np.float32(cfg.open_land))
    dens = np.where(roadside & (town < 0.2), np.float32(cfg.roadside), dens)
    dens = np.where((wf.bank >= 1.0) & (wf.bank < 9.0), np.float32(cfg.riverbank), dens)
    dens = np.where((forest > -0.03) & (town < 0.2), np.float32(cfg.forest_edge), dens)
    dens = np.where((forest > 0) & (town < 0.2), np.float32(cfg.forest), dens)
    garden = (town > 0.5) & ~road_near
    dens = np.where(garden, np.float32(cfg.garden), dens)
    dens = np.where(parks, np.float32(cfg.park), dens)
    dens = np.where(no_trees, np.float32(0.0), dens)

    cx, cy = trees.centres()
    cr = g.to_pixel(np.stack([cx, cy], -1))
    col = np.clip(np.round(cr[..., 0]).astype(np.int64), 0, g.width - 1)
    row = np.clip(np.round(cr[..., 1]).astype(np.int64), 0, g.height - 1)
    d = dens[row, col]
    # hedgerows on a share of the field boundaries (open land only)
    pc = parcels(plan, cx.ravel(), cy.ravel())
    edge = pc.edge.reshape(cx.shape)
    share = hash01(pc.key.reshape(cx.shape) // 7, seed=plan.seed + 5) < cfg.hedgerow_share
    hedge = (edge < 2.5) & share & (d <= cfg.open_land + 1e-6) & (d > 0)
    d = np.where(hedge, cfg.hedgerow, d)
    trees.set_density(d)
    small = garden[row, col] & ~parks[row, col]
    lo, hi = cfg.garden_scale
    trees.scale(np.where(small, lo + (hi - lo) * trees.pick, 1.0))


def building_bases(plan: WorldPlan, ground: np.ndarray, g: Grid, sink_m: float = 0.3) -> np.ndarray:
    """Base z of every building: the lowest ground under its corners and centre, minus ``sink_m``."""
    b = plan.buildings
    if len(b) == 0:
        return np.zeros(0)
    pts = np.concatenate([b.corners(), np.stack([b.cx, b.cy], -1)[:, None]], axis=1)
    return g.sample(ground, pts).min(axis=1) - sink_m


def canopy(trees: TreeField, g: Grid) -> np.ndarray:
    """Canopy height above ground on ``g`` (0 where no crown): a rounded crown profile per tree."""
    crowns, flat = trees.crowns_grid(g)
    out = np.zeros(g.height * g.width, np.float32)
    has = crowns.cover > 0
    out[flat[has]] = crowns.height[has] * (0.55 + 0.45 * np.sqrt(crowns.cover[has]))
    return out.reshape(g.shape)


def dsm(plan: WorldPlan, ground: np.ndarray, trees: TreeField, bases: np.ndarray, g: Grid) -> np.ndarray:
    """float32 DSM: ground + canopy, with building roofs burned in on the shrunk footprints."""
    out = ground + canopy(trees, g)
    ids = building_ids(plan, g, shrink_m=g.res)
    flat, k, _, v = building_local(plan, ids, g)
    if len(flat):
        out.ravel()[flat] = (bases[k] + roof_height(plan, k, v)).astype(np.float32)
    return out.astype(np.float32)
