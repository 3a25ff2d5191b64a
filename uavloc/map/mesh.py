"""``TexturedMesh``: one piece of true-3D map geometry (a building, a vehicle, a photogrammetry tile).

Vertices are float64 local ENU metres (or object-frame metres for a dynamic object); colour comes
either from a texture sampled at per-vertex ``uv`` (``v = 0`` is the texture's top row, i.e. its
first row in memory, unlike OpenGL/OBJ where ``v = 0`` is the bottom) or from per-vertex RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["TexturedMesh", "MAX_INSTANCE_ID"]

# Instance ids travel through a float32 render target: integers are exact below 2**24.
MAX_INSTANCE_ID = 2**24 - 2


def _rgb_u8(arr: object, name: str, ndim: int) -> np.ndarray:
    a = np.asarray(arr)
    if a.ndim == ndim and a.shape[-1] == 4:
        a = a[..., :3]
    if a.ndim != ndim or a.shape[-1] != 3 or a.dtype != np.uint8:
        raise InputError(
            f"{name} must be uint8 RGB of shape {'[h, w, 3]' if ndim == 3 else '[N, 3]'}, got {a.dtype} "
            f"{a.shape}; convert with np.clip(x, 0, 255).astype(np.uint8)"
        )
    return np.ascontiguousarray(a)


@dataclass(eq=False)
class TexturedMesh:
    """Triangle mesh with a texture (``uv`` + ``texture``) or per-vertex colours (``vertex_colors``)."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    instance_id: int = 0
    name: str = ""
    vertex_colors: np.ndarray | None = None

    def __post_init__(self) -> None:
        label = f"mesh {self.name!r}" if self.name else "mesh"
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
            raise InputError(f"{label}: vertices must be float [N>=3, 3] ENU metres, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError(f"{label}: vertices hold NaN or inf; drop those vertices and their faces")
        f = np.asarray(self.faces)
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
            raise InputError(
                f"{label}: faces must be integer [F>=1, 3] vertex indices, got {f.dtype} {f.shape}"
            )
        if f.min() < 0 or f.max() >= len(v):
            raise InputError(f"{label}: faces index vertices outside [0, {len(v)}); got {f.min()}..{f.max()}")
        self.vertices = np.ascontiguousarray(v)
        self.faces = np.ascontiguousarray(f, dtype=np.int64)
        has_tex = self.uv is not None or self.texture is not None
        if has_tex == (self.vertex_colors is not None):
            raise InputError(
                f"{label}: give either uv + texture or vertex_colors (exactly one colour source)"
            )
        if has_tex:
            if self.uv is None or self.texture is None:
                raise InputError(f"{label}: uv and texture go together; pass both")
            uv = np.asarray(self.uv, dtype=np.float64)
            if uv.shape != (len(v), 2) or not np.all(np.isfinite(uv)):
                raise InputError(f"{label}: uv must be finite [N, 2] = [{len(v)}, 2], got {uv.shape}")
            self.uv = np.ascontiguousarray(uv)
            self.texture = _rgb_u8(self.texture, f"{label}: texture", 3)
        else:
            col = _rgb_u8(self.vertex_colors, f"{label}: vertex_colors", 2)
            if len(col) != len(v):
                raise InputError(
                    f"{label}: vertex_colors must have one row per vertex ({len(v)}), got {len(col)}"
                )
            self.vertex_colors = col
        iid = self.instance_id
        if isinstance(iid, bool) or not isinstance(iid, (int, np.integer)) or not 0 <= iid <= MAX_INSTANCE_ID:
            raise InputError(f"{label}: instance_id must be an int in [0, {MAX_INSTANCE_ID}], got {iid!r}")
        self.instance_id = int(iid)

    @property
    def textured(self) -> bool:
        """True when colour comes from ``texture`` sampled at ``uv``."""
        return self.texture is not None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(lo [3], hi [3])`` of the vertices."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def transformed(self, T: np.ndarray) -> TexturedMesh:
        """A copy with vertices mapped by the 4x4 rigid transform ``T`` (e.g. object to world)."""
        T = np.asarray(T, dtype=np.float64)
        v = self.vertices @ T[:3, :3].T + T[:3, 3]
        return TexturedMesh(
            v, self.faces, self.uv, self.texture, self.instance_id, self.name, self.vertex_colors
        )
