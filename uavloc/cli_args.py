"""Parsers for command-line values shared by several ``uavloc`` commands (one-line errors on bad input)."""

from __future__ import annotations

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry.rotations import quat_normalize


def parse_pose7(text: str, flag: str) -> tuple[np.ndarray, np.ndarray]:
    """``'x,y,z,qw,qx,qy,qz'`` -> position ``[3]`` and unit quaternion ``[4]`` (w, x, y, z)."""
    try:
        values = np.array([float(v) for v in text.split(",")], np.float64)
    except ValueError:
        values = np.empty(0)
    if values.shape != (7,) or not np.all(np.isfinite(values)) or np.linalg.norm(values[3:]) < 1e-9:
        raise InputError(f"{flag} {text!r}: give x,y,z,qw,qx,qy,qz (7 finite numbers, a non-zero quaternion)")
    return values[:3], quat_normalize(values[3:])
