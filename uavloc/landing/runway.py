"""The runway world frame of LandNet (papers/004 Fig. 1): ENU axes anchored at runway point A.

Point A is the left corner of the landing threshold (seen in the landing direction): the threshold
centre moved ``width/2`` to the left. The runway frame is the local ENU tangent frame at A (x east,
y north, z up, metres), so WGS84 -> ECEF -> ENU(A) is the chain of the paper's Eqs. (1)-(7). Landing
sequences store the threshold centre, compass heading and width in their manifest (``runway``);
exported LandNet models carry the same dictionary, so the runtime converts back to WGS84 without
the training data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, make_pose

KEYS = ("threshold_lat_deg", "threshold_lon_deg", "threshold_alt_m", "heading_compass_deg", "width_m")


@dataclass(frozen=True)
class Runway:
    """Threshold centre (WGS84 deg, ellipsoidal m), compass heading of the landing direction (deg), size (m)."""

    threshold_lat_deg: float
    threshold_lon_deg: float
    threshold_alt_m: float
    heading_compass_deg: float
    width_m: float = 45.0
    length_m: float = 2400.0
    designation: str = ""

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None, source: str = "runway") -> Runway:
        """Parse a manifest/metadata ``runway`` dictionary; a missing key is one line naming it."""
        if not isinstance(d, dict):
            raise DataError(f"{source}: no runway description (keys {', '.join(KEYS)})")
        missing = [k for k in KEYS if k not in d]
        if missing:
            raise DataError(f"{source}: runway lacks {', '.join(missing)} (needs {', '.join(KEYS)})")
        try:
            values = {k: float(d[k]) for k in (*KEYS, "length_m") if k in d}
        except (TypeError, ValueError) as exc:
            raise DataError(f"{source}: runway values must be numbers ({exc})") from None
        if not all(math.isfinite(v) for v in values.values()) or abs(values["threshold_lat_deg"]) > 90:
            raise DataError(f"{source}: runway values must be finite with |lat| <= 90, got {values}")
        return cls(**values, designation=str(d.get("designation", "")))

    def to_dict(self) -> dict[str, Any]:
        return {
            "threshold_lat_deg": self.threshold_lat_deg, "threshold_lon_deg": self.threshold_lon_deg,
            "threshold_alt_m": self.threshold_alt_m, "heading_compass_deg": self.heading_compass_deg,
            "width_m": self.width_m, "length_m": self.length_m, "designation": self.designation,
        }  # fmt: skip

    @property
    def threshold_frame(self) -> LocalFrame:
        return LocalFrame.from_deg(self.threshold_lat_deg, self.threshold_lon_deg, self.threshold_alt_m)

    @property
    def direction_enu(self) -> np.ndarray:
        """Unit landing direction (east, north) at the threshold."""
        h = math.radians(self.heading_compass_deg)
        return np.array([math.sin(h), math.cos(h)])

    @property
    def point_a(self) -> tuple[float, float, float]:
        """WGS84 (lat deg, lon deg, alt m) of point A, the left threshold corner."""
        d = self.direction_enu
        left = np.array([-d[1], d[0], 0.0]) * (self.width_m / 2.0)
        lat, lon, alt = self.threshold_frame.from_enu_deg(left)
        return float(lat), float(lon), float(alt)

    @property
    def frame(self) -> LocalFrame:
        """The runway world frame: ENU at point A."""
        return LocalFrame.from_deg(*self.point_a)

    def T_runway_from(self, frame: LocalFrame) -> np.ndarray:
        """4x4 transform taking points of another ENU frame (e.g. a map's) into the runway frame (via ECEF)."""
        a = self.frame
        R = a.R_enu_ecef @ frame.R_enu_ecef.T
        return make_pose(R, a.ecef_to_enu(frame.origin_ecef))
