"""WGS84 geodesy in numpy: geodetic (lat, lon, h) <-> ECEF <-> local ENU, and an anchored ``LocalFrame``.

Angles are radians, heights are metres above the WGS84 ellipsoid (not above the geoid/MSL).
Geodetic coordinates travel as separate arrays ``(lat, lon, h)`` that broadcast together;
Cartesian points (ECEF, ENU) are ``...x3`` arrays. ENU is x east, y north, z up at the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import as_float_array

__all__ = [
    "WGS84_A",
    "WGS84_F",
    "WGS84_B",
    "WGS84_E2",
    "geodetic_to_ecef",
    "ecef_to_geodetic",
    "rotation_enu_ecef",
    "ecef_to_enu",
    "enu_to_ecef",
    "geodetic_to_enu",
    "enu_to_geodetic",
    "LocalFrame",
]

WGS84_A = 6378137.0  # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_B = WGS84_A * (1.0 - WGS84_F)  # semi-minor axis [m]
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared


def _check_lat(lat: np.ndarray, name: str = "lat") -> np.ndarray:
    lat = as_float_array(lat, name)
    if np.any(np.abs(lat) > np.pi / 2 + 1e-12):
        raise ValueError(
            f"{name} must be radians in [-pi/2, pi/2], got up to {np.max(np.abs(lat)):.6g}; "
            "convert degrees with np.radians"
        )
    return lat


def geodetic_to_ecef(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Geodetic ``lat, lon`` (radians) and ellipsoidal height ``h`` (m), broadcast -> ECEF ``...x3`` (m)."""
    lat = _check_lat(lat)
    lon, h = as_float_array(lon, "lon"), as_float_array(h, "h")
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)  # prime-vertical radius of curvature
    return np.stack(
        [(n + h) * cl * np.cos(lon), (n + h) * cl * np.sin(lon), (n * (1.0 - WGS84_E2) + h) * sl], axis=-1
    )


def ecef_to_geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF ``...x3`` (m) -> ``(lat, lon, h)`` (radians, radians, m).

    Bowring's iteration on the parametric latitude (3 fixed passes, error < 1e-15 rad for heights from
    -10 km to beyond 1000 km); the height formula ``p cos(lat) + z sin(lat) - a sqrt(1 - e2 sin^2)``
    is exact at the poles. ``lon = 0`` on the polar axis.
    """
    xyz = as_float_array(xyz, "xyz", (3,))
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    beta = np.arctan2(z, (1.0 - WGS84_F) * p)
    for _ in range(3):
        sb, cb = np.sin(beta), np.cos(beta)
        lat = np.arctan2(z + _EP2 * WGS84_B * sb**3, p - WGS84_E2 * WGS84_A * cb**3)
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    sl = np.sin(lat)
    h = p * np.cos(lat) + z * sl - WGS84_A * np.sqrt(1.0 - WGS84_E2 * sl * sl)
    return lat, lon, h


def rotation_enu_ecef(lat0: np.ndarray, lon0: np.ndarray) -> np.ndarray:
    """``R_enu_ecef`` ``...x3x3`` at ``(lat0, lon0)``: rows are the east, north, up unit vectors in ECEF."""
    lat0 = _check_lat(lat0, "lat0")
    lon0 = as_float_array(lon0, "lon0")
    sl, cl, so, co = np.sin(lat0), np.cos(lat0), np.sin(lon0), np.cos(lon0)
    sl, cl, so, co = np.broadcast_arrays(sl, cl, so, co)
    zero = np.zeros_like(sl)
    east = np.stack([-so, co, zero], axis=-1)
    north = np.stack([-sl * co, -sl * so, cl], axis=-1)
    up = np.stack([cl * co, cl * so, sl], axis=-1)
    return np.stack([east, north, up], axis=-2)


def ecef_to_enu(xyz: np.ndarray, lat0: float, lon0: float, h0: float) -> np.ndarray:
    """ECEF points ``...x3`` -> ENU ``...x3`` of the frame anchored at ``(lat0, lon0, h0)``."""
    xyz = as_float_array(xyz, "xyz", (3,))
    R = rotation_enu_ecef(lat0, lon0)
    d = xyz - geodetic_to_ecef(lat0, lon0, h0)
    return np.einsum("...ij,...j->...i", R, d)


def enu_to_ecef(enu: np.ndarray, lat0: float, lon0: float, h0: float) -> np.ndarray:
    """ENU points ``...x3`` of the frame anchored at ``(lat0, lon0, h0)`` -> ECEF ``...x3``."""
    enu = as_float_array(enu, "enu", (3,))
    R = rotation_enu_ecef(lat0, lon0)
    return np.einsum("...ji,...j->...i", R, enu) + geodetic_to_ecef(lat0, lon0, h0)


def geodetic_to_enu(
    lat: np.ndarray, lon: np.ndarray, h: np.ndarray, lat0: float, lon0: float, h0: float
) -> np.ndarray:
    """Geodetic (radians, m) -> ENU ``...x3`` anchored at ``(lat0, lon0, h0)``."""
    return ecef_to_enu(geodetic_to_ecef(lat, lon, h), lat0, lon0, h0)


def enu_to_geodetic(
    enu: np.ndarray, lat0: float, lon0: float, h0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ENU ``...x3`` anchored at ``(lat0, lon0, h0)`` -> ``(lat, lon, h)`` (radians, m)."""
    return ecef_to_geodetic(enu_to_ecef(enu, lat0, lon0, h0))


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU world frame anchored at a WGS84 origin (``lat0, lon0`` radians, ``h0`` m ellipsoidal).

    Files store the origin in degrees (``lat0_deg``, ``lon0_deg``, ``h0``): see :meth:`to_dict`.
    """

    lat0: float
    lon0: float
    h0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat0", "lon0", "h0"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if abs(self.lat0) > math.pi / 2:
            raise ValueError(
                f"lat0 must be radians in [-pi/2, pi/2], got {self.lat0}; use LocalFrame.from_deg"
            )

    @classmethod
    def from_deg(cls, lat0_deg: float, lon0_deg: float, h0: float = 0.0) -> LocalFrame:
        """Build from an origin given in degrees (file/CLI boundary)."""
        return cls(math.radians(lat0_deg), math.radians(lon0_deg), h0)

    def to_dict(self) -> dict[str, float]:
        """JSON-friendly ``{"lat0_deg", "lon0_deg", "h0"}`` (degrees at the file boundary)."""
        return {"lat0_deg": math.degrees(self.lat0), "lon0_deg": math.degrees(self.lon0), "h0": self.h0}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LocalFrame:
        """Parse :meth:`to_dict` output; refuses missing or unknown keys."""
        keys = {"lat0_deg", "lon0_deg", "h0"}
        if not isinstance(d, dict) or set(d) != keys:
            got = sorted(d) if isinstance(d, dict) else type(d).__name__
            raise ValueError(
                f"origin must be a dict with exactly keys {sorted(keys)} (degrees, m), got {got}"
            )
        return cls.from_deg(d["lat0_deg"], d["lon0_deg"], d["h0"])

    @property
    def R_enu_ecef(self) -> np.ndarray:
        """3x3 rotation from ECEF to this frame's ENU axes."""
        return rotation_enu_ecef(self.lat0, self.lon0)

    @property
    def origin_ecef(self) -> np.ndarray:
        """The origin in ECEF (m)."""
        return geodetic_to_ecef(self.lat0, self.lon0, self.h0)

    def to_enu(self, lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Geodetic (radians, m) -> ENU ``...x3`` in this frame."""
        return geodetic_to_enu(lat, lon, h, self.lat0, self.lon0, self.h0)

    def from_enu(self, enu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ENU ``...x3`` in this frame -> ``(lat, lon, h)`` (radians, m)."""
        return enu_to_geodetic(enu, self.lat0, self.lon0, self.h0)

    def to_enu_deg(self, lat_deg: np.ndarray, lon_deg: np.ndarray, h: np.ndarray) -> np.ndarray:
        """As :meth:`to_enu` with degrees, for readers of files that store degrees."""
        return self.to_enu(np.radians(lat_deg), np.radians(lon_deg), h)

    def from_enu_deg(self, enu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`from_enu` returning ``(lat_deg, lon_deg, h)``, for writers of such files."""
        lat, lon, h = self.from_enu(enu)
        return np.degrees(lat), np.degrees(lon), h

    def ecef_to_enu(self, xyz: np.ndarray) -> np.ndarray:
        """ECEF ``...x3`` -> ENU ``...x3`` in this frame."""
        return ecef_to_enu(xyz, self.lat0, self.lon0, self.h0)

    def enu_to_ecef(self, enu: np.ndarray) -> np.ndarray:
        """ENU ``...x3`` in this frame -> ECEF ``...x3``."""
        return enu_to_ecef(enu, self.lat0, self.lon0, self.h0)

    def R_enu_enulocal(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """``...x3x3`` rotation from the ENU tangent frame at ``(lat, lon)`` into this frame's ENU.

        Attitudes from flight data are relative to the local level at the aircraft; at 1 km from the
        origin the two ENU frames already differ by ~1.6e-4 rad (0.009 deg), so compose with this.
        """
        R_local_ecef = rotation_enu_ecef(lat, lon)
        return self.R_enu_ecef @ np.swapaxes(R_local_ecef, -1, -2)
