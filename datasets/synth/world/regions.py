"""The named procedural regions: what kind of land each one is, where it is anchored, which are held out.

A region is (spec, seed): the spec fixes the character (relief, rivers, towns, forests, field sizes,
palette, WGS84 anchor), the seed fixes the layout. Training regions and test regions are disjoint
by name, like SynthCity-6's six unseen locations (three Swiss, three US); `TEST_REGIONS` is the
``synthcity6-test`` preset. Airfield regions carry a runway and are long in x for 3 deg approaches.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from uavloc.errors import ConfigError


@dataclass(frozen=True)
class RegionSpec:
    """Character of a region. Lengths in metres; the anchor in degrees (file/CLI boundary)."""

    name: str
    lat0_deg: float
    lon0_deg: float
    h0: float = 0.0  # ellipsoidal height of the ENU origin (m)
    size_m: tuple[float, float] = (2048.0, 2048.0)  # extent in x (east) and y (north), centred on the origin
    relief_m: float = 30.0  # peak-to-peak scale of the hills
    hill_cell_m: float = 900.0  # size of the largest hills
    ridged: bool = False  # sharp alpine ridges instead of rounded hills
    rivers: int = 1
    river_width_m: tuple[float, float] = (15.0, 35.0)
    main_roads: int = 3
    towns: int = 2
    town_radius_m: tuple[float, float] = (180.0, 320.0)
    block_m: tuple[float, float] = (55.0, 95.0)  # street spacing in towns
    tall_m: tuple[float, float] = (12.0, 36.0)  # building heights in town centres
    house_m: tuple[float, float] = (5.0, 9.0)  # eave heights of houses
    industrial: float = 0.3  # chance that a town has an industrial quarter
    farmsteads: int = 8  # small clusters of farm buildings along the main roads
    forest: float = 0.25  # fraction of open land under forest
    field_m: tuple[float, float] = (60.0, 220.0)  # field strip widths
    field_zones: int = 3  # patches of differently oriented field systems
    palette: str = "temperate"  # temperate | arid | autumn | alpine | lush
    airport: bool = False  # a runway with markings (LandNet approaches)
    extra: dict = field(default_factory=dict)

    def with_size(self, size_m: tuple[float, float]) -> RegionSpec:
        return replace(self, size_m=(float(size_m[0]), float(size_m[1])))


_T = RegionSpec
TRAIN_REGIONS: tuple[RegionSpec, ...] = (
    _T("po_valley", 45.10, 10.20, 70.0, relief_m=6, rivers=1, towns=2, forest=0.05, field_m=(70, 180)),
    _T("bavaria_hills", 48.30, 11.90, 520.0, relief_m=45, towns=2, forest=0.3, field_m=(40, 120)),
    _T(
        "swiss_midland",
        47.05,
        7.45,
        600.0,
        relief_m=60,
        towns=3,
        forest=0.3,
        field_m=(40, 110),
        palette="lush",
    ),
    _T(
        "alpine_valley",
        46.60,
        8.60,
        1100.0,
        relief_m=220,
        hill_cell_m=1400,
        ridged=True,
        towns=1,
        forest=0.45,
        field_m=(30, 80),
        palette="alpine",
        main_roads=2,
    ),
    _T("loire_river", 47.40, 0.70, 90.0, relief_m=15, rivers=2, river_width_m=(40, 80), towns=2, forest=0.15),
    _T(
        "iowa_grid",
        41.90,
        -93.60,
        300.0,
        relief_m=8,
        rivers=0,
        towns=1,
        field_m=(150, 400),
        field_zones=1,
        forest=0.03,
        main_roads=4,
        farmsteads=14,
    ),
    _T(
        "kansas_plains",
        38.50,
        -98.00,
        500.0,
        relief_m=10,
        rivers=1,
        river_width_m=(8, 15),
        towns=1,
        field_m=(200, 400),
        forest=0.02,
        palette="arid",
        farmsteads=10,
    ),
    _T(
        "ohio_suburbs",
        40.00,
        -83.00,
        240.0,
        relief_m=12,
        towns=4,
        town_radius_m=(250, 420),
        forest=0.2,
        industrial=0.6,
        block_m=(60, 110),
    ),
    _T("tuscany", 43.40, 11.30, 300.0, relief_m=90, towns=2, forest=0.25, palette="arid", field_m=(40, 140)),
    _T(
        "andalusia",
        37.40,
        -5.90,
        60.0,
        relief_m=35,
        towns=2,
        forest=0.08,
        palette="arid",
        field_m=(60, 200),
        tall_m=(9, 20),
    ),
    _T("jutland", 56.20, 9.50, 60.0, relief_m=20, towns=2, forest=0.25, palette="lush", field_m=(80, 220)),
    _T("quebec_forest", 46.80, -71.20, 100.0, relief_m=40, rivers=2, towns=1, forest=0.65, palette="autumn"),
)
TEST_REGIONS: tuple[RegionSpec, ...] = (
    _T(
        "thun_like",
        46.75,
        7.63,
        610.0,
        relief_m=80,
        rivers=1,
        river_width_m=(35, 55),
        towns=2,
        forest=0.3,
        palette="lush",
    ),
    _T(
        "kirchlindach_like",
        47.00,
        7.42,
        640.0,
        relief_m=40,
        rivers=0,
        towns=2,
        forest=0.25,
        field_m=(40, 100),
        palette="lush",
        farmsteads=12,
    ),
    _T(
        "lausanne_like",
        46.52,
        6.63,
        500.0,
        relief_m=120,
        towns=3,
        town_radius_m=(260, 420),
        forest=0.2,
        tall_m=(12, 30),
    ),
    _T(
        "chicago_like",
        41.88,
        -87.63,
        150.0,
        relief_m=4,
        rivers=1,
        towns=4,
        town_radius_m=(350, 550),
        block_m=(70, 100),
        tall_m=(20, 80),
        forest=0.05,
        industrial=0.8,
    ),
    _T(
        "newyork_like",
        40.70,
        -73.90,
        10.0,
        relief_m=8,
        rivers=1,
        river_width_m=(60, 120),
        towns=4,
        town_radius_m=(380, 600),
        block_m=(60, 80),
        tall_m=(20, 90),
        forest=0.05,
    ),
    _T(
        "california_like",
        34.40,
        -119.70,
        20.0,
        relief_m=70,
        towns=2,
        forest=0.1,
        palette="arid",
        field_m=(60, 160),
        tall_m=(8, 20),
    ),
)
AIRFIELD_REGIONS: tuple[RegionSpec, ...] = (
    _T(
        "airfield_pucheng_like",
        34.94,
        109.58,
        480.0,
        size_m=(7168.0, 2048.0),
        relief_m=12,
        rivers=0,
        towns=2,
        forest=0.08,
        palette="arid",
        airport=True,
        field_m=(60, 160),
    ),
    _T(
        "airfield_temperate",
        48.10,
        11.30,
        540.0,
        size_m=(7168.0, 2048.0),
        relief_m=20,
        rivers=1,
        towns=2,
        forest=0.25,
        airport=True,
    ),
)
ALL_REGIONS: tuple[RegionSpec, ...] = TRAIN_REGIONS + TEST_REGIONS + AIRFIELD_REGIONS
PRESETS: dict[str, tuple[str, ...]] = {
    "train": tuple(r.name for r in TRAIN_REGIONS),
    "synthcity6-test": tuple(r.name for r in TEST_REGIONS),
    "airfields": tuple(r.name for r in AIRFIELD_REGIONS),
}


def region_spec(name: str) -> RegionSpec:
    """The spec of a named region; a one-line error lists the names otherwise."""
    for spec in ALL_REGIONS:
        if spec.name == name:
            return spec
    raise ConfigError(f"unknown region {name!r}; choose from {', '.join(r.name for r in ALL_REGIONS)}")


def region_names(selection: str | list[str] | tuple[str, ...]) -> list[str]:
    """Expand a preset name, 'all', or a comma/space list of names into region names (validated)."""
    items = selection.replace(",", " ").split() if isinstance(selection, str) else list(selection)
    names: list[str] = []
    for item in items:
        if item == "all":
            names += [r.name for r in ALL_REGIONS]
        elif item in PRESETS:
            names += PRESETS[item]
        else:
            names.append(region_spec(item).name)
    return list(dict.fromkeys(names))
