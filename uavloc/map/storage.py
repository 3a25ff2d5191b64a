"""GeoMap on disk: ``manifest.json`` (format, version, frame, units, grid) + ``dsm.npy``, ``ortho.npy``,
``mesh_###.npz``. Arrays are written first and the manifest last, each atomically, so a folder with
a manifest is always complete; readers validate the manifest and every array's shape and dtype.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DataError
from ..geometry import LocalFrame
from ..io_atomic import atomic_write, write_json_atomic
from .mesh import TexturedMesh

if TYPE_CHECKING:
    from .geomap import GeoMap

__all__ = ["FORMAT", "FORMAT_VERSION", "geomap_manifest", "save_geomap", "load_geomap"]

FORMAT = "uavloc.geomap"
FORMAT_VERSION = 1
_MESH_KEYS = ("vertices", "faces", "uv", "texture", "vertex_colors")


def geomap_manifest(gm: GeoMap) -> dict[str, Any]:
    """The manifest dict of ``gm`` (what ``manifest.json`` holds)."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": gm.name,
        "frame": gm.frame.to_dict(),
        "units": {"length": "m", "angles_in_file": "deg"},
        "heights": "ENU z of frame: metres above the origin's WGS84 ellipsoidal height h0",
        "grid": {
            "x0": gm.x0,
            "y0": gm.y0,
            "resolution_m": list(gm.resolution_m),
            "shape": list(gm.shape),
            "convention": "dsm[r, c] is the height at ENU (x0 + c*dx, y0 - r*dy), a cell centre; NaN = nodata",
        },
        "dsm": "dsm.npy",
        "ortho": "ortho.npy",
        "ortho_shape": list(gm.ortho.shape),
        "render_dsm": gm.render_dsm,
        "meshes": [
            {
                "file": f"mesh_{i:03d}.npz",
                "name": m.name,
                "instance_id": m.instance_id,
                "textured": m.textured,
            }
            for i, m in enumerate(gm.meshes)
        ],
    }


def _save_npy(path: Path, arr: np.ndarray) -> None:
    with atomic_write(path, "wb") as fh:
        np.save(fh, arr, allow_pickle=False)


def save_geomap(gm: GeoMap, folder: str | Path) -> Path:
    """Write ``gm`` into ``folder`` (created if needed); returns the manifest path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = geomap_manifest(gm)
    _save_npy(folder / "dsm.npy", gm.dsm)
    _save_npy(folder / "ortho.npy", gm.ortho)
    for entry, mesh in zip(manifest["meshes"], gm.meshes):
        arrays = {k: getattr(mesh, k) for k in _MESH_KEYS if getattr(mesh, k) is not None}
        with atomic_write(folder / entry["file"], "wb") as fh:
            np.savez(fh, **arrays)
    path = folder / "manifest.json"
    write_json_atomic(path, manifest)
    return path


def _load_npy(path: Path, shape: list[int], dtype: type) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read ({exc}); re-save the map") from None
    if list(arr.shape) != list(shape) or arr.dtype != dtype:
        raise DataError(
            f"{path}: holds {arr.dtype} {list(arr.shape)}, manifest says {np.dtype(dtype)} {shape}; re-save the map"
        )
    return arr


def load_geomap(folder: str | Path) -> GeoMap:
    """Read a folder written by :func:`save_geomap`."""
    from .geomap import GeoMap

    folder = Path(folder)
    path = folder / "manifest.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(
            f"{path}: not found; {folder} is not a saved GeoMap (write one with GeoMap.save)"
        ) from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise DataError(f"{path}: format is {manifest.get('format')!r}, expected {FORMAT!r}")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DataError(
            f"{path}: format_version {manifest.get('format_version')!r} is not {FORMAT_VERSION}; "
            "upgrade uavloc or re-save the map"
        )
    try:
        grid = manifest["grid"]
        frame = LocalFrame.from_dict(manifest["frame"])
        dsm = _load_npy(folder / manifest["dsm"], grid["shape"], np.float32)
        ortho = _load_npy(folder / manifest["ortho"], manifest["ortho_shape"], np.uint8)
        meshes = []
        for entry in manifest["meshes"]:
            mpath = folder / entry["file"]
            try:
                with np.load(mpath, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in _MESH_KEYS if k in z.files}
            except (OSError, ValueError) as exc:
                raise DataError(f"{mpath}: cannot read ({exc}); re-save the map") from None
            meshes.append(TexturedMesh(**arrays, instance_id=entry["instance_id"], name=entry["name"]))
        return GeoMap(
            frame,
            dsm,
            grid["x0"],
            grid["y0"],
            tuple(grid["resolution_m"]),
            ortho,
            meshes,
            render_dsm=bool(manifest.get("render_dsm", True)),
            name=str(manifest.get("name", "")),
        )
    except (KeyError, TypeError) as exc:
        raise DataError(f"{path}: missing or malformed field {exc}; re-save the map") from None
    except ValueError as exc:  # LocalFrame / TexturedMesh / GeoMap validation
        raise DataError(f"{path}: {exc}") from None
