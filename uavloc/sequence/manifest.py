"""The manifest of a geo-localization sequence (``<seq>/manifest.json``): what it holds, in which units.

A sequence folder (PiLoT/UAVD4L-compatible, DESIGN.md)::

    <seq>/manifest.json     this file (format, version, frames, units, origin, camera, condition ...)
    <seq>/images/<name>     RGB frames (png or jpg)
    <seq>/poses.txt         "name lon lat alt roll pitch yaw" per frame (degrees, m; see poses.py)
    <seq>/intrinsics.txt    optional, per frame: "name width height fx fy cx cy k1 k2 p1 p2 k3"
    <seq>/timestamps.txt    "name t_s" per frame
    <seq>/depth/<stem>.png  optional: 16-bit camera-space z, metres = value * depth.scale_m (0 = none)
    <seq>/depth/<stem>.npy  ... or float32 metres
    <seq>/targets.txt       optional: "name target_id u v lon lat alt visible" per target in the image
    <seq>/tracks.txt        optional: "name target_id kind x y z lon lat alt heading_deg" per target

``complete`` is false while a writer is still filling the folder; readers refuse incomplete ones.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, PinholeCamera

FORMAT = "uavloc.geoloc_sequence"
FORMAT_VERSION = 1
POSE_CONVENTION = (
    "PiLoT: R_enu_cam = Rz(yaw) Ry(roll) Rx(pitch) of an OpenGL camera (x right, y up, z back) in the ENU "
    "tangent frame at the camera's lon/lat; OpenCV camera = that with y, z flipped; alt = WGS84 ellipsoidal "
    "height; all zeros = nadir with image top north (uavloc/sequence/poses.py)"
)
UNITS = {
    "lon_lat": "deg (WGS84)",
    "alt": "m above the WGS84 ellipsoid",
    "angles": "deg",
    "depth": "m (camera z)",
}
DEPTH_FORMATS = ("png16", "npy")
IMAGE_FORMATS = ("png", "jpg")
REQUIRED = ("format", "format_version", "frames", "units", "origin", "images", "complete")


def make_manifest(
    frames: int,
    origin: LocalFrame,
    camera: PinholeCamera | None,
    image_format: str = "png",
    depth: dict[str, Any] | None = None,
    targets: bool = False,
    **meta: Any,
) -> dict[str, Any]:
    """A manifest dict; ``camera=None`` means per-frame intrinsics in ``intrinsics.txt``."""
    if image_format not in IMAGE_FORMATS:
        raise DataError(f"image format {image_format!r}: choose from {', '.join(IMAGE_FORMATS)}")
    if depth is not None and depth.get("format") not in DEPTH_FORMATS:
        raise DataError(f"depth format {depth.get('format')!r}: choose from {', '.join(DEPTH_FORMATS)}")
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "frames": int(frames),
        "units": dict(UNITS),
        "pose_convention": POSE_CONVENTION,
        "origin": origin.to_dict(),
        "camera": None if camera is None else camera.to_dict(),
        "intrinsics": "manifest" if camera is not None else "intrinsics.txt",
        "images": {"folder": "images", "format": image_format},
        "depth": depth,
        "targets": bool(targets),
        "complete": False,
        **meta,
    }


def validate_manifest(m: Any, path: Path) -> dict[str, Any]:
    """Check a manifest read from ``path``; returns it, or raises a one-line DataError naming the field."""
    if not isinstance(m, dict):
        raise DataError(f"{path}: not a JSON object")
    missing = [k for k in REQUIRED if k not in m]
    if missing:
        raise DataError(f"{path}: missing fields {missing}; is this a {FORMAT} manifest?")
    if m["format"] != FORMAT:
        raise DataError(f"{path}: format is {m['format']!r}, expected {FORMAT!r}")
    if m["format_version"] != FORMAT_VERSION:
        raise DataError(
            f"{path}: format_version {m['format_version']} is not supported (this reader: {FORMAT_VERSION})"
        )
    if not m["complete"]:
        raise DataError(
            f"{path}: sequence incomplete (generation interrupted?); rerun the same command to resume it"
        )
    if not isinstance(m["frames"], int) or m["frames"] < 1:
        raise DataError(f"{path}: frames must be a positive integer, got {m['frames']!r}")
    try:
        LocalFrame.from_dict(m["origin"])
    except (ValueError, TypeError) as exc:
        raise DataError(f"{path}: origin: {exc}") from None
    if m.get("camera") is not None:
        try:
            PinholeCamera.from_dict(m["camera"])
        except (ValueError, TypeError) as exc:
            raise DataError(f"{path}: camera: {exc}") from None
    elif m.get("intrinsics") != "intrinsics.txt":
        raise DataError(
            f"{path}: no camera and no per-frame intrinsics; set camera or intrinsics='intrinsics.txt'"
        )
    if m["images"].get("format") not in IMAGE_FORMATS:
        raise DataError(f"{path}: images.format {m['images'].get('format')!r} is not one of {IMAGE_FORMATS}")
    depth = m.get("depth")
    if depth is not None:
        if depth.get("format") not in DEPTH_FORMATS:
            raise DataError(f"{path}: depth.format {depth.get('format')!r} is not one of {DEPTH_FORMATS}")
        if depth["format"] == "png16" and not (
            isinstance(depth.get("scale_m"), (int, float)) and depth["scale_m"] > 0
        ):
            raise DataError(f"{path}: depth.scale_m must be a positive number of metres per 16-bit step")
    return m


def read_manifest(folder: Path) -> dict[str, Any]:
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        raise DataError(f"{folder}: no manifest.json; pass camera= and origin= to read a bare PiLoT folder")
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: unreadable JSON ({exc})") from None
    return validate_manifest(m, path)
