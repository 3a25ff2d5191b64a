"""Georeferenced maps in a local ENU frame: DSM + orthophoto (+ true-3D meshes), loaders, tiles.

- :class:`GeoMap`: DSM heights (ENU z) on an ENU-aligned grid of cell centres, orthophoto over the
  cells' footprint, extra :class:`TexturedMesh` geometry; ``.npy`` + JSON manifest on disk.
- :func:`load_geotiff_map`: DSM/orthophoto GeoTIFFs in any CRS, resampled onto an ENU grid.
- :func:`load_mesh_map`: OBJ/PLY/glTF via trimesh (DSM/ortho rasterised from the mesh).
- :mod:`uavloc.map.tiles`: terrain tiles with bounding boxes and levels of detail;
  :mod:`uavloc.map.frustum`: view-frustum culling.
- :func:`read_opensfm_shots`: OpenSfM/ODM camera poses and intrinsics as ``T_cw`` + PinholeCamera.
"""

from .frustum import box_distance, boxes_in_frustum, frustum_planes
from .geomap import GeoMap
from .geotiff import load_geotiff_map
from .interp import bilinear
from .mesh import MAX_INSTANCE_ID, TexturedMesh
from .meshfile import load_mesh_map, read_meshes
from .opensfm import OpenSfMShot, opensfm_camera, opensfm_R_cw, read_opensfm_cameras, read_opensfm_shots
from .rasterize import rasterize_topdown
from .tiles import TerrainTile, TileLevel, grid_triangles, terrain_tiles

__all__ = [
    "GeoMap", "TexturedMesh", "MAX_INSTANCE_ID", "load_geotiff_map", "load_mesh_map", "read_meshes",
    "bilinear", "rasterize_topdown", "TerrainTile", "TileLevel", "terrain_tiles", "grid_triangles", "frustum_planes",
    "boxes_in_frustum", "box_distance", "OpenSfMShot", "opensfm_camera", "opensfm_R_cw", "read_opensfm_cameras",
    "read_opensfm_shots",
]  # fmt: skip
