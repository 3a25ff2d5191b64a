"""Read textured or vertex-coloured meshes (OBJ, PLY, glTF/GLB, ...) with trimesh into a GeoMap.

Coordinates: by default the file's vertices are already ENU metres of ``frame``. With ``crs`` they
are projected coordinates of that CRS (plus ``offset``, e.g. OpenDroneMap's
``odm_textured_model_geo.obj`` is UTM minus the offset in ``odm_georeferencing``) and heights (plus
``height_offset_m``, see ``geotiff.py``), converted exactly per vertex to ENU. glTF is y-up: pass
``up="y"``. trimesh's ``uv`` has ``v = 0`` at the image bottom; ``TexturedMesh`` has it at the top.
The map's DSM and orthophoto are rasterised top-down from the meshes (``render_dsm=False``: the
renderer draws the meshes themselves).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import DataError, InputError
from ..geometry import LocalFrame
from .geomap import GeoMap
from .mesh import TexturedMesh
from .rasterize import rasterize_topdown

__all__ = ["load_mesh_map", "read_meshes"]

_UP = {"z": np.eye(3), "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])}  # y-up -> z-up (x, -z, y)


def _image_rgb(img) -> np.ndarray | None:
    if img is None:
        return None
    return np.asarray(img.convert("RGB"), dtype=np.uint8)


def _to_textured(geom, name: str, instance_id: int, R_up: np.ndarray) -> TexturedMesh | None:
    if len(geom.faces) == 0:
        return None
    visual = geom.visual
    kind = getattr(visual, "kind", None)
    if kind == "face":
        geom = geom.copy()
        geom.unmerge_vertices()  # one vertex per face corner, so face colours become vertex colours
        visual = geom.visual
    verts = np.asarray(geom.vertices, dtype=np.float64) @ R_up.T
    faces = np.asarray(geom.faces, dtype=np.int64)
    if kind == "texture" and getattr(visual, "uv", None) is not None:
        mat = visual.material
        tex = _image_rgb(getattr(mat, "image", None) or getattr(mat, "baseColorTexture", None))
        if tex is not None:
            uv = np.asarray(visual.uv, dtype=np.float64).copy()
            uv[:, 1] = 1.0 - uv[:, 1]
            return TexturedMesh(verts, faces, uv, tex, instance_id, name)
        colour = getattr(mat, "main_color", None)
        colors = np.tile(np.asarray(colour if colour is not None else (200, 200, 200))[:3], (len(verts), 1))
        return TexturedMesh(
            verts, faces, instance_id=instance_id, name=name, vertex_colors=colors.astype(np.uint8)
        )
    if kind in ("vertex", "face"):
        colors = np.asarray(visual.vertex_colors)[:, :3].astype(np.uint8)
    else:
        colors = np.full((len(verts), 3), 200, np.uint8)
    return TexturedMesh(verts, faces, instance_id=instance_id, name=name, vertex_colors=colors)


def read_meshes(path: str | Path, up: str = "z", instance_id: int = 0) -> list[TexturedMesh]:
    """All geometries of a mesh file (scene transforms applied) as TexturedMeshes in file coordinates."""
    import trimesh

    path = Path(path)
    if up not in _UP:
        raise InputError(f"up must be 'z' or 'y' (the file's vertical axis), got {up!r}")
    if not path.is_file():
        raise DataError(f"mesh file {path}: not found")
    try:
        scene = trimesh.load_scene(path)
    except Exception as exc:  # trimesh raises many types for a bad file
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(
            f"mesh file {path}: cannot be read by trimesh ({msg}); use OBJ, PLY or glTF"
        ) from None
    out = []
    for i, geom in enumerate(scene.dump()):
        if not hasattr(geom, "faces"):
            continue  # point clouds, paths
        m = _to_textured(geom, f"{path.stem}:{i}", instance_id, _UP[up])
        if m is not None:
            out.append(m)
    if not out:
        raise DataError(f"mesh file {path}: holds no triangle mesh")
    return out


def _project_to_enu(m: TexturedMesh, frame: LocalFrame, crs, offset, height_offset_m: float) -> TexturedMesh:
    from rasterio.crs import CRS
    from rasterio.warp import transform

    v = m.vertices + np.asarray(offset, dtype=np.float64)
    lon, lat = transform(CRS.from_user_input(crs), "EPSG:4326", v[:, 0], v[:, 1])
    enu = frame.to_enu_deg(np.asarray(lat), np.asarray(lon), v[:, 2] + height_offset_m)
    return TexturedMesh(enu, m.faces, m.uv, m.texture, m.instance_id, m.name, m.vertex_colors)


def load_mesh_map(
    path: str | Path,
    frame: LocalFrame,
    *,
    crs: str | None = None,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    up: str = "z",
    height_offset_m: float = 0.0,
    resolution_m: float = 0.5,
    instance_id: int = 0,
    name: str = "",
) -> GeoMap:
    """Mesh file -> GeoMap whose ``meshes`` are the file's and whose DSM/ortho are rasterised from them."""
    if not isinstance(frame, LocalFrame):
        raise InputError(f"frame must be a uavloc.geometry.LocalFrame, got {type(frame).__name__}")
    res = float(resolution_m)
    if not (math.isfinite(res) and res > 0):
        raise InputError(f"resolution_m must be positive metres, got {resolution_m!r}")
    meshes = read_meshes(path, up, instance_id)
    if crs is not None:
        meshes = [_project_to_enu(m, frame, crs, offset, height_offset_m) for m in meshes]
    elif any(offset) or height_offset_m:
        meshes = [m.transformed(_shift(offset, height_offset_m)) for m in meshes]
    lo = np.min([m.bounds()[0] for m in meshes], axis=0)
    hi = np.max([m.bounds()[1] for m in meshes], axis=0)
    W = max(2, int(math.ceil((hi[0] - lo[0]) / res)) + 1)
    H = max(2, int(math.ceil((hi[1] - lo[1]) / res)) + 1)
    x0, y0 = float(lo[0]), float(hi[1])
    dsm, ortho = rasterize_topdown(meshes, x0, y0, (res, res), (H, W))
    if not np.any(np.isfinite(dsm)):
        raise DataError(f"mesh file {path}: no surface faces upwards (is the file y-up? pass up='y')")
    gm = GeoMap(frame, dsm, x0, y0, (res, res), ortho, meshes, render_dsm=False, name=name or Path(path).stem)
    return gm


def _shift(offset, dz: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(offset, dtype=np.float64) + np.array([0.0, 0.0, dz])
    return T
