"""Bare-earth terrain of a plan on a grid: fBm hills, river valleys and beds, road and runway grading.

Heights are ENU z in metres (the plan's datum already subtracted, so the median ground is near 0).
"""

from __future__ import annotations

import cv2
import numpy as np

from .grid import Grid
from .layout import Water, roads, water
from .plan import ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY, WorldPlan, shape_terrain


def _blur(a: np.ndarray, sigma_px: float) -> np.ndarray:
    k = int(2 * round(3 * sigma_px) + 1)
    return cv2.GaussianBlur(a, (k, k), sigma_px, borderType=cv2.BORDER_REFLECT)


def smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def terrain(plan: WorldPlan, g: Grid, river_fields: Water | None = None) -> np.ndarray:
    """float32 ``[H, W]`` bare-earth heights on ``g``."""
    spec = plan.spec
    h = shape_terrain(plan.terrain_noise.grid(g), spec).astype(np.float32) - np.float32(plan.datum)
    h += np.float32(0.04 * spec.relief_m + 0.6) * plan.detail_noise.grid(g)

    wf = river_fields if river_fields is not None else water(plan, g)
    if plan.rivers:
        # valley: blend towards the bank level within a few river widths, then the bed below the water
        valley = np.float32(3.0) * wf.half * 2 + np.float32(80.0)
        t = smoothstep(wf.bank / valley)
        bank_level = wf.level + np.float32(1.2)
        h = np.where(wf.bank < valley, bank_level + (h - bank_level) * t, h)
        depth = np.float32(1.5) + wf.half / np.float32(10.0)
        bed = wf.level - depth * (1.0 - (wf.centre_dist / wf.half) ** 2)
        h = np.where(wf.bank < 0, bed, h).astype(np.float32)

    graded = roads(plan, g, extra_m=6.0, kinds=(ROAD_MAIN, ROAD_STREET, ROAD_TAXIWAY)) > 0
    if graded.any():
        w = _blur(graded.astype(np.float32), 4.0 / g.res)
        h = h * (1 - w) + _blur(h, 15.0 / g.res) * w
        if plan.rivers:  # bridges: roads keep a deck above the water
            bridge = graded & (wf.bank < 4.0)
            h = np.where(bridge, np.maximum(h, wf.level + np.float32(3.5)), h)

    rw = plan.runway
    if rw is not None:
        xs, ys = g.xs[None, :] - rw.x_thr, g.ys[:, None] - rw.y_thr
        a = xs * np.float32(rw.axis[0]) + ys * np.float32(rw.axis[1])
        c = xs * np.float32(rw.normal[0]) + ys * np.float32(rw.normal[1])
        out_a = np.maximum(np.maximum(-300.0 - a, a - (rw.length + 300.0)), 0.0)
        out_c = np.maximum(np.abs(c) - 260.0, 0.0)
        w = 1.0 - smoothstep(np.sqrt(out_a**2 + out_c**2) / 300.0)
        h = (h * (1 - w) + np.float32(rw.elevation) * w).astype(np.float32)
    return h.astype(np.float32)
