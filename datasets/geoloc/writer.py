"""Write a geo-localization sequence (layout in manifest.py): atomic per file, resumable, byte-deterministic.

Per frame the depth map, then a small sidecar (``.frames/<stem>.json``: the formatted pose line,
intrinsics, timestamp, target lines), then the image - the image is written last and is the frame's
commit mark. An interrupted run leaves only whole files; `SequenceWriter.pending` lists the frames
still to do (no image, or a missing depth/sidecar), so a rerun renders exactly those. `finalize`
assembles poses.txt & co. from the sidecars in frame order, writes the manifest with
``complete: true`` and removes the sidecars. Nothing time- or machine-dependent is written, so the
same inputs give byte-identical files.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.io_atomic import atomic_text_file, write_bytes_atomic, write_json_atomic
from uavloc.sequence.manifest import make_manifest
from uavloc.sequence.poses import pose_line

SIDECARS = ".frames"


def intrinsics_line(name: str, cam: PinholeCamera) -> str:
    d = " ".join(f"{v:.8g}" for v in cam.dist)
    return f"{name} {cam.width} {cam.height} {cam.fx:.6f} {cam.fy:.6f} {cam.cx:.6f} {cam.cy:.6f} {d}"


PNG_LEVEL = 1  # zlib level: fast; level 9 saves ~15 % more space at ~5x the time


def encode_image(rgb: np.ndarray, fmt: str, jpeg_quality: int = 95) -> bytes:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise DataError(f"image must be uint8 RGB [H, W, 3], got {rgb.dtype} {rgb.shape}")
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if fmt == "jpg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
    )
    ok, buf = cv2.imencode("." + fmt, np.ascontiguousarray(rgb[..., ::-1]), params)
    if not ok:
        raise DataError(f"could not encode a {fmt} image")
    return buf.tobytes()


def encode_depth_png16(depth: np.ndarray, scale_m: float) -> tuple[bytes, int]:
    """16-bit PNG of ``depth / scale_m`` (0 = no depth); returns the bytes and how many pixels were out of range."""
    d = np.asarray(depth, np.float64)
    q = np.where(np.isfinite(d) & (d > 0), np.round(d / scale_m), 0)
    over = int(np.sum(q > 65535))
    q = np.where(q > 65535, 0, q).astype(np.uint16)
    ok, buf = cv2.imencode(".png", q, [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
    if not ok:
        raise DataError("could not encode a 16-bit depth PNG")
    return buf.tobytes(), over


def encode_npy(arr: np.ndarray) -> bytes:
    import io

    b = io.BytesIO()
    np.save(b, np.ascontiguousarray(arr, dtype=np.float32), allow_pickle=False)
    return b.getvalue()


class SequenceWriter:
    """Fill ``folder`` with the frames ``names`` (in this order), possibly over several runs."""

    def __init__(
        self,
        folder: str | Path,
        names: list[str],
        origin: LocalFrame,
        camera: PinholeCamera | None = None,
        image_format: str = "png",
        depth_format: str | None = "png16",
        depth_scale_m: float = 0.05,
        targets: bool = False,
        jpeg_quality: int = 95,
        **meta: Any,
    ):
        self.folder = Path(folder)
        self.names = list(names)
        if len(set(self.names)) != len(self.names) or not self.names:
            raise DataError(f"{self.folder}: frame names must be unique and non-empty")
        self.origin, self.camera = origin, camera
        self.image_format, self.jpeg_quality = image_format, jpeg_quality
        self.depth_format, self.depth_scale_m = depth_format, float(depth_scale_m)
        self.targets = bool(targets)
        depth = None
        if depth_format is not None:
            depth = {"format": depth_format, "folder": "depth"}
            if depth_format == "png16":
                depth["scale_m"] = self.depth_scale_m
        self.manifest = make_manifest(len(self.names), origin, camera, image_format, depth, targets, **meta)
        self._check_or_start()

    # ------------------------------------------------------------------ state
    @property
    def path_manifest(self) -> Path:
        return self.folder / "manifest.json"

    def _identity(self, m: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in m.items() if k not in ("complete", "depth_out_of_range")}

    def _check_or_start(self) -> None:
        if self.path_manifest.is_file():
            try:
                old = json.loads(self.path_manifest.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError):
                old = None
            fresh = json.loads(json.dumps(self.manifest))
            if old is None or self._identity(old) != self._identity(fresh):
                raise DataError(
                    f"{self.folder} already holds a different sequence (manifest differs); delete it or write elsewhere"
                )
            self.complete = bool(old.get("complete"))
            return
        self.complete = False
        for sub in ("images", SIDECARS) + (("depth",) if self.depth_format else ()):
            (self.folder / sub).mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.path_manifest, self.manifest)

    def _stem(self, name: str) -> str:
        return Path(name).stem

    def _paths(self, name: str) -> dict[str, Path]:
        stem = self._stem(name)
        p = {"image": self.folder / "images" / name, "sidecar": self.folder / SIDECARS / f"{stem}.json"}
        if self.depth_format == "png16":
            p["depth"] = self.folder / "depth" / f"{stem}.png"
        elif self.depth_format == "npy":
            p["depth"] = self.folder / "depth" / f"{stem}.npy"
        return p

    def is_done(self, name: str) -> bool:
        if self.complete:
            return True
        return all(p.is_file() for p in self._paths(name).values())

    def pending(self) -> list[str]:
        """Frames still to write, in order."""
        return [] if self.complete else [n for n in self.names if not self.is_done(n)]

    # ------------------------------------------------------------------ frames
    def write_frame(
        self,
        name: str,
        rgb: np.ndarray,
        T_cw: np.ndarray,
        t: float | None = None,
        depth: np.ndarray | None = None,
        camera: PinholeCamera | None = None,
        targets: list[str] | None = None,
        tracks: list[str] | None = None,
        extra: dict[str, Any] | None = None,
        encoded_depth: tuple[bytes, int] | None = None,
    ) -> None:
        """Write one frame; ``targets``/``tracks`` are preformatted lines (see `target_lines`); ``extra``
        (JSON) is kept for `on_finalize` of subclasses that write more files."""
        if self.complete:
            return
        if name not in self.names:
            raise DataError(f"{name}: not a frame of {self.folder}")
        cam = camera or self.camera
        if cam is None:
            raise DataError(f"{name}: no camera given and the sequence has no per-sequence camera")
        paths = self._paths(name)
        over = 0
        if self.depth_format is not None:
            if depth is None and encoded_depth is None:
                raise DataError(f"{name}: the sequence stores depth; pass depth=")
            if encoded_depth is not None:  # the same depth shared by several sequences, encoded once
                data, over = encoded_depth
            elif self.depth_format == "png16":
                data, over = encode_depth_png16(depth, self.depth_scale_m)
            else:
                data = encode_npy(depth)
            write_bytes_atomic(paths["depth"], data)
        side = {
            "pose": pose_line(name, self.origin, T_cw),
            "t": None if t is None else round(float(t), 6),
            "intrinsics": intrinsics_line(name, cam) if self.camera is None else None,
            "targets": list(targets or []),
            "tracks": list(tracks or []),
            "depth_out_of_range": over,
            "extra": extra,
        }
        write_json_atomic(paths["sidecar"], side)
        write_bytes_atomic(paths["image"], encode_image(rgb, self.image_format, self.jpeg_quality))

    # ------------------------------------------------------------------ finish
    def finalize(self) -> Path:
        """Assemble the text files and mark the sequence complete (all frames must be written)."""
        if self.complete:
            return self.folder
        todo = self.pending()
        if todo:
            raise DataError(
                f"{self.folder}: {len(todo)} frames not written yet (first {todo[0]}); write them first"
            )
        sides = [json.loads(self._paths(n)["sidecar"].read_text(encoding="utf-8")) for n in self.names]
        with atomic_text_file(self.folder / "poses.txt") as fh:
            fh.writelines(s["pose"] + "\n" for s in sides)
        if all(s["t"] is not None for s in sides):
            with atomic_text_file(self.folder / "timestamps.txt") as fh:
                fh.writelines(f"{n} {s['t']:.6f}\n" for n, s in zip(self.names, sides))
        if self.camera is None:
            with atomic_text_file(self.folder / "intrinsics.txt") as fh:
                fh.writelines(s["intrinsics"] + "\n" for s in sides)
        if self.targets:
            with atomic_text_file(self.folder / "targets.txt") as fh:
                fh.write("# name target_id u v lon lat alt visible\n")
                fh.writelines(line + "\n" for s in sides for line in s["targets"])
            with atomic_text_file(self.folder / "tracks.txt") as fh:
                fh.write("# name target_id kind x y z lon lat alt heading_deg\n")
                fh.writelines(line + "\n" for s in sides for line in s["tracks"])
        self.on_finalize(sides)
        manifest = dict(self.manifest)
        manifest["complete"] = True
        manifest["depth_out_of_range"] = int(sum(s["depth_out_of_range"] for s in sides))
        write_json_atomic(self.path_manifest, manifest)
        shutil.rmtree(self.folder / SIDECARS, ignore_errors=True)
        self.complete = True
        return self.folder

    def encode_depth(self, depth: np.ndarray) -> tuple[bytes, int]:
        """Depth as this sequence stores it (bytes, pixels out of range), for `write_frame(encoded_depth=...)`."""
        if self.depth_format == "png16":
            return encode_depth_png16(depth, self.depth_scale_m)
        return encode_npy(depth), 0

    def on_finalize(self, sides: list[dict[str, Any]]) -> None:
        """Hook: write extra files from the per-frame sidecars (before the manifest is completed)."""


def target_lines(
    name: str, frame: LocalFrame, observations, tracks=None, index: int | None = None
) -> tuple[list[str], list[str]]:
    """Formatted ``targets.txt`` lines of observations (`datasets.synth.targets.TargetObservation`) and
    ``tracks.txt`` lines of all tracks at frame ``index``."""
    obs_lines = []
    for o in observations:
        lat, lon, alt = (float(v) for v in frame.from_enu_deg(np.asarray(o.centre_enu, float)))
        obs_lines.append(
            f"{name} {o.target_id} {o.u:.4f} {o.v:.4f} {lon:.10f} {lat:.10f} {alt:.4f} {int(o.visible)}"
        )
    track_lines = []
    for tr in tracks or []:
        p = tr.centre()[index]
        lat, lon, alt = (float(v) for v in frame.from_enu_deg(p))
        hd = float(np.degrees(tr.heading[index]) % 360.0)
        track_lines.append(
            f"{name} {tr.target_id} {tr.kind} {p[0]:.4f} {p[1]:.4f} {p[2]:.4f} {lon:.10f} {lat:.10f} {alt:.4f} {hd:.4f}"
        )
    return obs_lines, track_lines
