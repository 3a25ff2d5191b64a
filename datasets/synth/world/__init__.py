"""The procedural world: seeded regions (terrain, rivers, roads, fields, forests, towns, runways) as GeoMaps.

    region = generate_region("swiss_midland", seed=0)        # plan -> DSM, orthophoto, night map, meshes
    save_region(region, "out/maps/swiss_midland")             # GeoMap.save (day + night), ground, world.json
    saved = load_region("out/maps/swiss_midland")             # .day / .night GeoMaps, .roads(), .runway()

Modules: regions (named specs, held-out test regions), plan (vector layout), noise/trees/grid (world-space
fields), layout/terrain/surface (rasters, DSM), markings/palettes/ortho (textures), meshes (3D buildings),
region (assembly and files).
"""

from .region import Region, SavedRegion, WorldConfig, generate_region, load_region, save_region
from .regions import (
    AIRFIELD_REGIONS,
    ALL_REGIONS,
    PRESETS,
    TEST_REGIONS,
    TRAIN_REGIONS,
    RegionSpec,
    region_names,
    region_spec,
)

__all__ = [
    "Region", "SavedRegion", "WorldConfig", "generate_region", "load_region", "save_region", "RegionSpec",
    "region_spec", "region_names", "ALL_REGIONS", "TRAIN_REGIONS", "TEST_REGIONS", "AIRFIELD_REGIONS", "PRESETS",
]  # fmt: skip
