"""Land-cover colours per palette (display RGB in 0-1), chosen from aerial imagery by eye."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Palette:
    grass: tuple[float, float, float]
    crops: tuple[tuple[float, float, float], ...]  # field colours; the first two are sown as grass/pasture
    forest: tuple[tuple[float, float, float], ...]  # crown colours
    understory: tuple[float, float, float]
    soil: tuple[float, float, float]
    water_shallow: tuple[float, float, float] = (0.30, 0.34, 0.26)
    water_deep: tuple[float, float, float] = (0.07, 0.15, 0.17)
    sand: tuple[float, float, float] = (0.66, 0.60, 0.47)
    lawn: tuple[float, float, float] = (0.33, 0.48, 0.20)
    paving: tuple[float, float, float] = (0.55, 0.54, 0.51)
    asphalt: tuple[float, float, float] = (0.30, 0.30, 0.31)
    dirt: tuple[float, float, float] = (0.52, 0.45, 0.35)
    rock: tuple[float, float, float] = (0.52, 0.51, 0.48)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), np.float32)


PALETTES: dict[str, Palette] = {
    "temperate": Palette(
        grass=(0.31, 0.43, 0.19),
        crops=(
            (0.33, 0.46, 0.20),
            (0.38, 0.50, 0.23),
            (0.74, 0.65, 0.38),
            (0.43, 0.34, 0.25),
            (0.78, 0.74, 0.34),
            (0.46, 0.56, 0.26),
            (0.69, 0.61, 0.44),
            (0.28, 0.40, 0.16),
            (0.55, 0.47, 0.33),
        ),
        forest=((0.13, 0.23, 0.10), (0.17, 0.28, 0.12), (0.10, 0.18, 0.09), (0.22, 0.32, 0.14)),
        understory=(0.07, 0.11, 0.05),
        soil=(0.45, 0.37, 0.28),
    ),
    "lush": Palette(
        grass=(0.30, 0.47, 0.18),
        crops=(
            (0.32, 0.50, 0.19),
            (0.37, 0.54, 0.22),
            (0.64, 0.60, 0.34),
            (0.40, 0.33, 0.24),
            (0.74, 0.71, 0.33),
            (0.44, 0.58, 0.24),
            (0.27, 0.44, 0.15),
            (0.52, 0.50, 0.30),
        ),
        forest=((0.11, 0.22, 0.09), (0.15, 0.27, 0.11), (0.09, 0.17, 0.08), (0.19, 0.31, 0.12)),
        understory=(0.06, 0.11, 0.05),
        soil=(0.42, 0.35, 0.27),
    ),
    "arid": Palette(
        grass=(0.56, 0.51, 0.34),
        crops=(
            (0.52, 0.50, 0.33),
            (0.60, 0.55, 0.37),
            (0.74, 0.62, 0.42),
            (0.62, 0.47, 0.33),
            (0.34, 0.44, 0.21),
            (0.79, 0.71, 0.50),
            (0.46, 0.45, 0.28),
            (0.68, 0.55, 0.38),
        ),
        forest=((0.25, 0.30, 0.16), (0.30, 0.33, 0.19), (0.21, 0.26, 0.14), (0.34, 0.36, 0.22)),
        understory=(0.30, 0.28, 0.20),
        soil=(0.66, 0.52, 0.37),
        lawn=(0.40, 0.48, 0.24),
        water_shallow=(0.36, 0.40, 0.32),
    ),
    "autumn": Palette(
        grass=(0.38, 0.44, 0.22),
        crops=(
            (0.40, 0.46, 0.23),
            (0.44, 0.48, 0.25),
            (0.66, 0.58, 0.38),
            (0.41, 0.33, 0.25),
            (0.60, 0.52, 0.36),
            (0.35, 0.42, 0.20),
        ),
        forest=(
            (0.50, 0.28, 0.10),
            (0.62, 0.42, 0.12),
            (0.14, 0.22, 0.10),
            (0.42, 0.16, 0.09),
            (0.55, 0.50, 0.16),
            (0.12, 0.19, 0.09),
        ),
        understory=(0.12, 0.10, 0.06),
        soil=(0.40, 0.33, 0.26),
    ),
    "alpine": Palette(
        grass=(0.34, 0.50, 0.20),
        crops=((0.36, 0.52, 0.21), (0.42, 0.55, 0.25), (0.30, 0.46, 0.17), (0.50, 0.55, 0.30)),
        forest=((0.08, 0.16, 0.08), (0.10, 0.19, 0.09), (0.12, 0.21, 0.10), (0.07, 0.13, 0.07)),
        understory=(0.05, 0.09, 0.05),
        soil=(0.45, 0.40, 0.32),
    ),
}


def palette(name: str) -> Palette:
    return PALETTES.get(name, PALETTES["temperate"])
