"""``Scene``: what the renderer draws, as CPU arrays ready for upload (no GL here, picklable).

A scene is a list of drawables (terrain tiles and meshes) and a list of textures. Every drawable's
vertices are float32 offsets from a float64 ``origin`` (camera-relative rendering composes
``T_cw @ [T_world_object] @ translate(origin)`` in float64, then casts). Static drawables have world
bounding boxes for frustum culling; dynamic ones keep object-frame boxes and get a per-draw model
matrix from ``object_poses[instance_id]`` (not drawn when their id has no pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..map.geomap import GeoMap
from ..map.mesh import TexturedMesh
from ..map.tiles import terrain_tiles

__all__ = ["Drawable", "Scene"]


@dataclass(eq=False)
class Drawable:
    """One draw call's data. ``uv`` + ``texture`` index, or ``colors`` (float32 0..1) per vertex."""

    origin: np.ndarray
    positions: np.ndarray
    indices: np.ndarray
    uv: np.ndarray | None
    colors: np.ndarray | None
    texture: int
    instance_id: int
    dynamic: bool
    lo: np.ndarray
    hi: np.ndarray
    name: str = ""
    repeat: bool = False
    # levels of detail of a terrain tile: (first index, surface index count, skirt index count, error_m)
    lods: list[tuple[int, int, int, float]] | None = None


class Scene:
    """Terrain tiles + meshes. Build with :meth:`from_geomap` and/or :meth:`add_mesh`."""

    def __init__(self) -> None:
        self.drawables: list[Drawable] = []
        self.textures: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self.drawables)

    @classmethod
    def from_geomap(cls, geomap: GeoMap, tile_cells: int = 128) -> Scene:
        """Terrain tiles of the DSM textured with the orthophoto (unless ``render_dsm`` is False) + the map's meshes."""
        if not isinstance(geomap, GeoMap):
            raise InputError(f"Scene.from_geomap needs a uavloc.map.GeoMap, got {type(geomap).__name__}")
        scene = cls()
        if geomap.render_dsm:
            tex = scene._add_texture(geomap.ortho)
            for t in terrain_tiles(geomap, tile_cells):
                name = f"terrain r{t.rows[0]} c{t.cols[0]}"
                parts, lods, first = [], [], 0
                for lv in t.levels:
                    parts += [lv.indices, lv.skirt]
                    lods.append((first, lv.indices.size, lv.skirt.size, lv.error_m))
                    first += lv.indices.size + lv.skirt.size
                idx = np.concatenate([p.reshape(-1, 3) for p in parts]).astype(np.uint32)
                d = Drawable(
                    t.origin, t.positions, idx, t.uv, None, tex, 0, False, t.lo, t.hi, name, lods=lods
                )
                scene.drawables.append(d)
        for mesh in geomap.meshes:
            scene.add_mesh(mesh)
        return scene

    def _add_texture(self, image: np.ndarray) -> int:
        for i, t in enumerate(self.textures):
            if t is image:
                return i
        self.textures.append(image)
        return len(self.textures) - 1

    def add_mesh(self, mesh: TexturedMesh, dynamic: bool = False) -> int:
        """Add a mesh (world ENU vertices, or object-frame vertices when ``dynamic``); returns its index."""
        if not isinstance(mesh, TexturedMesh):
            raise InputError(f"add_mesh needs a uavloc.map.TexturedMesh, got {type(mesh).__name__}")
        lo, hi = mesh.bounds()
        origin = (lo + hi) / 2
        pos = (mesh.vertices - origin).astype(np.float32)
        idx = mesh.faces.astype(np.uint32)
        if mesh.textured:
            tex = self._add_texture(mesh.texture)
            d = Drawable(
                origin, pos, idx, mesh.uv.astype(np.float32), None, tex, mesh.instance_id, dynamic, lo, hi
            )
            d.repeat = bool(np.any(mesh.uv < 0) or np.any(mesh.uv > 1))
        else:
            col = (mesh.vertex_colors.astype(np.float32) / 255.0).astype(np.float32)
            d = Drawable(origin, pos, idx, None, col, -1, mesh.instance_id, bool(dynamic), lo, hi)
        d.dynamic = bool(dynamic)
        d.name = mesh.name
        self.drawables.append(d)
        return len(self.drawables) - 1

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World AABB ``(lo, hi)`` of the static drawables (dynamic ones move; they are not included)."""
        static = [d for d in self.drawables if not d.dynamic]
        if not static:
            return np.zeros(3), np.zeros(3)
        return np.min([d.lo for d in static], axis=0), np.max([d.hi for d in static], axis=0)
