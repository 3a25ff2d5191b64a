"""Read OpenSfM / OpenDroneMap camera poses (``shots.geojson``) and intrinsics (``cameras.json``).

OpenSfM conventions, converted here once:
- a shot's ``rotation`` is the axis-angle (Rodrigues) vector of ``R_cw``, and ``translation`` is
  ``t = -R_cw c``; both live in OpenSfM's reconstruction frame, a topocentric ENU frame at the
  reconstruction's ``reference_lla`` (x east, y north, z up). The camera frame is OpenCV's (x right,
  y down, z forward).
- ODM's ``odm_report/shots.geojson`` (the version with properties filename/focal/width/height/
  rotation and no ``translation``) copies ``rotation`` unchanged from ``reconstruction.json`` and
  gives the camera centre as lon/lat/alt (converted through ``geocoords_transformation.txt`` and UTM).
  So ``R_cw`` refers to the topocentric frame at ``reference_lla``, which ODM does not export; we use
  the mean of the camera centres (OpenSfM's own default reference is the mean GPS position), and
  rotate into the target ``LocalFrame`` with ``R_ref<-frame``; the two tangent frames differ by
  ~distance/6371 km (2e-5 rad for 100 m), so the choice only matters for large surveys.
- ``focal`` is normalised by ``max(width, height)``; pixel ``u = size * x_img + width / 2 - 0.5``, so
  ``cx = width / 2 - 0.5`` (pixel centres at integer coordinates, as here). ``perspective`` cameras
  have radial ``k1, k2`` on undistorted normalised coordinates, identical to OpenCV's ``k1, k2``.
  ``brown`` adds ``focal_x/focal_y``, ``c_x/c_y`` (normalised offsets of the principal point) and
  ``k3, p1, p2`` (OpenCV order and formula).
- Altitudes are in the datum of the source's heights (see ``geotiff.py``); ``height_offset_m`` is
  added to reach ellipsoidal height, and must be the same one used for the DSM.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from ..geometry import LocalFrame, PinholeCamera, make_pose, so3_exp

__all__ = ["OpenSfMShot", "opensfm_camera", "read_opensfm_cameras", "read_opensfm_shots", "opensfm_R_cw"]


@dataclass(frozen=True, eq=False)
class OpenSfMShot:
    """One camera: ``name``, intrinsics, ``T_cw`` into the target ``LocalFrame``, and the raw centre."""

    name: str
    camera: PinholeCamera
    T_cw: np.ndarray
    lat_deg: float
    lon_deg: float
    alt: float


def _num(d: dict, key: str, where: str, default: float | None = None) -> float:
    v = d.get(key, default)
    try:
        v = float(v)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v):
        raise DataError(f"{where}: field {key!r} must be a finite number, got {d.get(key, default)!r}")
    return v


def opensfm_camera(d: dict[str, Any], where: str = "camera", focal: float | None = None) -> PinholeCamera:
    """OpenSfM camera dict (``perspective`` or ``brown``) -> PinholeCamera; ``focal`` overrides the dict's."""
    kind = d.get("projection_type", "perspective")
    W, H = int(_num(d, "width", where)), int(_num(d, "height", where))
    if W <= 0 or H <= 0:
        raise DataError(f"{where}: width and height must be positive pixels, got {W}x{H}")
    size = max(W, H)
    dist_keys = {"perspective": ("k1", "k2"), "simple_radial": ("k1",), "radial": ("k1", "k2")}
    dist_keys["brown"] = ("k1", "k2", "p1", "p2", "k3")
    if kind not in dist_keys:
        raise DataError(f"{where}: projection_type {kind!r} is not supported ({', '.join(dist_keys)})")
    if focal is not None:
        fx = fy = focal
    elif kind == "perspective":
        fx = fy = _num(d, "focal", where)
    else:
        fx, fy = _num(d, "focal_x", where), _num(d, "focal_y", where)
    cx_n = 0.0 if kind == "perspective" else _num(d, "c_x", where, 0.0)
    cy_n = 0.0 if kind == "perspective" else _num(d, "c_y", where, 0.0)
    coeffs = {k: _num(d, k, where, 0.0) for k in dist_keys[kind]}
    dist = tuple(coeffs.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3"))
    if not (fx > 0 and fy > 0):
        raise DataError(f"{where}: focal must be positive (normalised by max(width, height)), got {fx}, {fy}")
    try:
        return PinholeCamera(
            W, H, fx * size, fy * size, W / 2 - 0.5 + cx_n * size, H / 2 - 0.5 + cy_n * size, dist
        )
    except ValueError as exc:
        raise DataError(f"{where}: {exc}") from None


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{what} {path}: not found") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{what} {path}: not valid JSON ({exc})") from None


def read_opensfm_cameras(path: str | Path) -> dict[str, dict[str, Any]]:
    """``cameras.json`` -> ``{camera_id: camera dict}`` (validated lazily by :func:`opensfm_camera`)."""
    data = _read_json(Path(path), "cameras file")
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise DataError(
            f"cameras file {path}: expected an object {{camera_id: {{projection_type, width, ...}}}}"
        )
    return data


def opensfm_R_cw(
    rotation: np.ndarray, frame: LocalFrame, ref_lat_deg: float, ref_lon_deg: float
) -> np.ndarray:
    """OpenSfM axis-angle ``R_cw`` (topocentric frame at the reference) -> ``R_cw`` of ``frame``'s ENU."""
    R_sfm = so3_exp(np.asarray(rotation, dtype=np.float64))
    R_frame_ref = frame.R_enu_enulocal(np.radians(ref_lat_deg), np.radians(ref_lon_deg))
    return R_sfm @ R_frame_ref.T  # x_ref = R_frame_ref^T x_frame


def read_opensfm_shots(
    shots_path: str | Path,
    frame: LocalFrame,
    cameras_path: str | Path | None = None,
    *,
    height_offset_m: float = 0.0,
    reference_lla_deg: tuple[float, float, float] | None = None,
) -> list[OpenSfMShot]:
    """ODM ``shots.geojson`` (+ ``cameras.json`` for distortion) -> shots with ``T_cw`` in ``frame``.

    A shot's own ``focal`` (refined by the reconstruction) wins over the camera file's; the camera
    file gives the distortion when its width and height match. ``reference_lla_deg`` is OpenSfM's
    ``reference_lla`` (lat, lon, alt) if known, else the mean camera centre.
    """
    shots_path = Path(shots_path)
    data = _read_json(shots_path, "shots file")
    feats = data.get("features") if isinstance(data, dict) else None
    if not isinstance(feats, list) or not feats:
        raise DataError(f"shots file {shots_path}: expected a GeoJSON FeatureCollection with camera features")
    cams = read_opensfm_cameras(cameras_path) if cameras_path is not None else {}
    rows = []
    for i, f in enumerate(feats):
        props = f.get("properties", {}) if isinstance(f, dict) else {}
        name = str(props.get("filename", f"feature {i}"))
        where = f"shots file {shots_path}, {name}"
        try:
            lon, lat, alt = (float(v) for v in f["geometry"]["coordinates"][:3])
            rot = np.asarray(props["rotation"], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise DataError(
                f"{where}: needs geometry.coordinates [lon, lat, alt] and properties.rotation [3]"
            ) from None
        if rot.shape != (3,) or not np.all(np.isfinite(rot)) or not all(map(math.isfinite, (lon, lat, alt))):
            raise DataError(f"{where}: rotation [3] and coordinates [lon, lat, alt] must be finite numbers")
        rows.append((name, props, lon, lat, alt, rot))
    if reference_lla_deg is None:
        reference_lla_deg = tuple(float(np.mean([r[k] for r in rows])) for k in (3, 2, 4))
    out = []
    for name, props, lon, lat, alt, rot in rows:
        where = f"shots file {shots_path}, {name}"
        cam_dict = {
            "projection_type": "perspective",
            "width": props.get("width"),
            "height": props.get("height"),
        }
        for cd in cams.values():
            if cd.get("width") == props.get("width") and cd.get("height") == props.get("height"):
                cam_dict = dict(cd)
                break
        focal = _num(props, "focal", where) if "focal" in props else None
        camera = opensfm_camera(cam_dict, where, focal)
        R = opensfm_R_cw(rot, frame, reference_lla_deg[0], reference_lla_deg[1])
        c = frame.to_enu_deg(lat, lon, alt + height_offset_m)
        out.append(OpenSfMShot(name, camera, make_pose(R, -R @ c), lat, lon, alt))
    return out
