"""Landing sequences (LandNet, DESIGN.md "Landing"): images + ``poses.csv`` + ``calibration.json``.

A landing folder is a geo-localization sequence (`datasets.geoloc`: images, camera poses in the
PiLoT ``poses.txt``, depth, manifest) plus the aircraft's own data::

    <seq>/poses.csv         timestamp,lat,lon,alt,roll,pitch,yaw,height_ft
                            s, deg, deg, m (WGS84 ellipsoidal, body/IMU origin), deg (body FRD w.r.t. the
                            local NED, ZYX), ft above the runway
    <seq>/calibration.json  intrinsics + distortion, camera-to-body rotation and lever arm (LandNet Table 2)

The camera pose is ``T_cw = (T_wb T_bc)^-1``; the reader recomputes it from poses.csv and the
calibration, and `LandingSequence.check` compares that with poses.txt.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from datasets.geoloc.reader import Sequence
from datasets.geoloc.writer import SequenceWriter
from uavloc.errors import DataError
from uavloc.geometry import R_ENU_NED, euler_to_matrix, invert, make_pose, so3_log, split_pose
from uavloc.io_atomic import atomic_text_file, write_json_atomic

CSV_FIELDS = ("timestamp", "lat", "lon", "alt", "roll", "pitch", "yaw", "height_ft")


class LandingWriter(SequenceWriter):
    """`SequenceWriter` that also writes poses.csv (from each frame's ``extra['aircraft']``) and the calibration."""

    def __init__(self, *args: Any, calibration: dict[str, Any], **kw: Any):
        self.calibration = calibration
        super().__init__(*args, landing=True, **kw)

    def on_finalize(self, sides: list[dict[str, Any]]) -> None:
        with atomic_text_file(self.folder / "poses.csv") as fh:
            fh.write(",".join(CSV_FIELDS) + "\n")
            for s in sides:
                a = s["extra"]["aircraft"]
                fh.write(
                    f"{a['timestamp']:.6f},{a['lat']:.10f},{a['lon']:.10f},{a['alt']:.4f},{a['roll']:.6f},"
                    f"{a['pitch']:.6f},{a['yaw']:.6f},{a['height_ft']:.3f}\n"
                )
        write_json_atomic(self.folder / "calibration.json", self.calibration)


class LandingSequence(Sequence):
    """A landing sequence: the geo-localization reader + aircraft poses and the calibration."""

    @classmethod
    def open(cls, folder: str | Path, camera=None, origin=None) -> LandingSequence:  # type: ignore[override]
        seq = super().open(folder, camera, origin)
        seq.__class__ = cls
        folder = Path(folder)
        path = folder / "poses.csv"
        if not path.is_file():
            raise DataError(f"{path}: missing; a landing sequence needs poses.csv ({','.join(CSV_FIELDS)})")
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        if not rows or any(k not in rows[0] for k in CSV_FIELDS[:7]):
            raise DataError(f"{path}: header must start with {','.join(CSV_FIELDS[:7])}")
        if len(rows) != len(seq):
            raise DataError(f"{path}: {len(rows)} rows for {len(seq)} images")
        try:
            seq.aircraft = {k: np.array([float(r[k]) for r in rows]) for k in CSV_FIELDS if k in rows[0]}
        except ValueError as exc:
            raise DataError(f"{path}: non-numeric value ({exc})") from None
        for k, v in seq.aircraft.items():
            if not np.all(np.isfinite(v)):
                raise DataError(
                    f"{path}: column {k} holds NaN/inf at row {int(np.argmin(np.isfinite(v))) + 2}"
                )
        cpath = folder / "calibration.json"
        if not cpath.is_file():
            raise DataError(f"{cpath}: missing; a landing sequence needs the camera-to-body calibration")
        seq.calibration = json.loads(cpath.read_text(encoding="utf-8"))
        try:
            cb = seq.calibration["camera_to_body"]
            seq.R_bc = np.asarray(cb["R_bc"], float).reshape(3, 3)
            seq.t_bc = np.asarray(cb["lever_arm_m"], float).reshape(3)
        except (KeyError, ValueError, TypeError) as exc:
            raise DataError(
                f"{cpath}: camera_to_body.R_bc (3x3) and lever_arm_m (3) required ({exc})"
            ) from None
        return seq

    def T_wb(self) -> np.ndarray:
        """``[N, 4, 4]`` body -> map ENU from poses.csv (attitude w.r.t. the local NED at the aircraft)."""
        a = self.aircraft
        p = self.origin.to_enu_deg(a["lat"], a["lon"], a["alt"])
        R_nb = euler_to_matrix(np.radians(np.stack([a["yaw"], a["pitch"], a["roll"]], -1)), "ZYX")
        R_wb = self.origin.R_enu_enulocal(np.radians(a["lat"]), np.radians(a["lon"])) @ R_ENU_NED @ R_nb
        return make_pose(R_wb, p)

    def T_cw_from_aircraft(self) -> np.ndarray:
        return invert(self.T_wb() @ make_pose(self.R_bc, self.t_bc))

    def check(self) -> tuple[float, float]:
        """Largest (position m, rotation rad) gap between poses.txt and poses.csv + calibration."""
        A, B = split_pose(invert(self.T_cw)), split_pose(invert(self.T_cw_from_aircraft()))
        dp = float(np.max(np.linalg.norm(A[1] - B[1], axis=-1)))
        dr = float(np.max(np.linalg.norm(so3_log(np.swapaxes(A[0], -1, -2) @ B[0]), axis=-1)))
        return dp, dr
