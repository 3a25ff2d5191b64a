"""Sliced inference for frames much larger than the network input (SAHI-style): overlapping tiles + merge.

Tiny targets survive because each tile is run at (near) native resolution instead of shrinking the
whole frame; boxes of all tiles (and optionally one full-frame pass for large targets) are mapped back
to frame pixels and merged by class-aware NMS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.errors import InputError


@dataclass(frozen=True)
class TileConfig:
    """``size`` px square tiles overlapping by ``overlap`` (fraction of the tile); ``full_frame`` adds a whole-frame pass."""

    size: int = 640
    overlap: float = 0.2
    full_frame: bool = True
    merge_iou: float = 0.5

    def __post_init__(self) -> None:
        if self.size < 32:
            raise InputError(f"tile size {self.size}: must be >= 32 px")
        if not 0.0 <= self.overlap < 1.0:
            raise InputError(f"tile overlap {self.overlap}: must lie in [0, 1)")


def _starts(length: int, tile: int, step: int) -> np.ndarray:
    if length <= tile:
        return np.zeros(1, dtype=np.int64)
    starts = np.arange(0, length - tile + 1, step, dtype=np.int64)
    if starts[-1] + tile < length:  # the last tile flush with the border, never past it
        starts = np.append(starts, length - tile)
    return starts


def tile_origins(height: int, width: int, config: TileConfig) -> np.ndarray:
    """[T,2] (x0, y0) of tiles covering a ``height`` x ``width`` frame (row-major)."""
    step = max(1, int(round(config.size * (1.0 - config.overlap))))
    xs = _starts(width, config.size, step)
    ys = _starts(height, config.size, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def needs_tiling(height: int, width: int, config: TileConfig | None) -> bool:
    return config is not None and (height > config.size or width > config.size)
