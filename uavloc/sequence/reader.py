"""Read a geo-localization sequence (ours, or a bare PiLoT/UAVD4L folder given its camera and origin).

`Sequence.open` validates everything it can without decoding images: the manifest, every pose line
(7 fields, finite numbers, latitude in range), the intrinsics, that every listed image exists, and
the depth files when the manifest promises depth. Each problem is one line naming the file, the line
and the field. Images and depth are decoded lazily per frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, PinholeCamera
from uavloc.sequence.manifest import read_manifest
from uavloc.sequence.poses import pilot_pose_to_T_cw

POSE_FIELDS = ("lon", "lat", "alt", "roll", "pitch", "yaw")


@dataclass
class TargetRecord:
    name: str
    target_id: int
    u: float
    v: float
    lon: float
    lat: float
    alt: float
    visible: bool


def _numbers(path: Path, lineno: int, fields: list[str], names: tuple[str, ...]) -> list[float]:
    out = []
    for value, name in zip(fields, names):
        try:
            v = float(value)
        except ValueError:
            raise DataError(f"{path}:{lineno}: {name} is {value!r}, not a number") from None
        if not np.isfinite(v):
            raise DataError(f"{path}:{lineno}: {name} is {value}; poses must be finite")
        out.append(v)
    return out


def read_poses(path: Path) -> tuple[list[str], np.ndarray]:
    """``poses.txt`` -> (names, ``[N, 6]`` lon lat alt roll pitch yaw in degrees / m)."""
    if not path.is_file():
        raise DataError(
            f"{path}: missing; a sequence needs poses.txt with 'name lon lat alt roll pitch yaw' lines"
        )
    names, rows = [], []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) != 7:
            raise DataError(
                f"{path}:{lineno}: {len(parts)} fields, expected 7 (name lon lat alt roll pitch yaw)"
            )
        vals = _numbers(path, lineno, parts[1:], POSE_FIELDS)
        if abs(vals[1]) > 90:
            raise DataError(f"{path}:{lineno}: lat {vals[1]} outside [-90, 90]; are lon and lat swapped?")
        names.append(parts[0])
        rows.append(vals)
    if not names:
        raise DataError(f"{path}: no pose lines")
    if len(set(names)) != len(names):
        raise DataError(f"{path}: repeated image names")
    return names, np.array(rows, float)


def read_intrinsics(path: Path) -> dict[str, PinholeCamera]:
    cams = {}
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) not in (7, 11, 12):
            raise DataError(f"{path}:{lineno}: expected 'name width height fx fy cx cy [k1 k2 p1 p2 [k3]]'")
        try:
            w, h = int(parts[1]), int(parts[2])
            vals = [float(v) for v in parts[3:]]
            cams[parts[0]] = PinholeCamera(w, h, *vals[:4], dist=tuple(vals[4:]) or (0.0,) * 5)
        except ValueError as exc:
            raise DataError(f"{path}:{lineno}: bad intrinsics: {exc}") from None
    return cams


class Sequence:
    """A readable sequence: names, poses (``T_cw`` in the origin's ENU), cameras, lazy images/depth."""

    def __init__(
        self,
        folder: Path,
        manifest: dict,
        names: list[str],
        poses_deg: np.ndarray,
        cameras: list[PinholeCamera],
    ):
        self.folder = folder
        self.manifest = manifest
        self.names = names
        self.poses_deg = poses_deg
        self.cameras = cameras
        self.origin = LocalFrame.from_dict(manifest["origin"])
        lon, lat, alt, roll, pitch, yaw = poses_deg.T
        self.T_cw = pilot_pose_to_T_cw(self.origin, lon, lat, alt, roll, pitch, yaw)
        self._targets: dict[str, list[TargetRecord]] | None = None
        self.timestamps = self._read_timestamps()

    # ------------------------------------------------------------------ open
    @classmethod
    def open(
        cls,
        folder: str | Path,
        camera: PinholeCamera | None = None,
        origin: LocalFrame | None = None,
        check_files: bool = True,
    ) -> Sequence:
        """Open and validate; a folder without manifest (a real PiLoT release) needs ``camera`` and ``origin``.

        ``check_files=False`` skips the per-frame image/depth existence checks: the runtime flies over
        a missing frame (logging it) instead of refusing the whole flight.
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise DataError(f"{folder}: not a folder")
        if (folder / "manifest.json").is_file():
            manifest = read_manifest(folder)
        else:
            if camera is None or origin is None:
                raise DataError(
                    f"{folder}: no manifest.json; pass camera= and origin= to read a bare PiLoT folder"
                )
            fmt = "jpg" if any((folder / "images").glob("*.jpg")) else "png"
            manifest = {
                "format": "pilot_bare", "frames": 0, "origin": origin.to_dict(), "camera": camera.to_dict(),
                "images": {"folder": "images", "format": fmt}, "depth": None, "targets": (folder / "targets.txt").is_file(),
            }  # fmt: skip
        names, poses = read_poses(folder / "poses.txt")
        if manifest["format"] != "pilot_bare" and len(names) != manifest["frames"]:
            raise DataError(
                f"{folder}/poses.txt: {len(names)} poses but the manifest says frames={manifest['frames']}"
            )
        if manifest.get("camera") is not None:
            cam = PinholeCamera.from_dict(manifest["camera"]) if camera is None else camera
            cameras = [cam] * len(names)
        else:
            path = folder / "intrinsics.txt"
            if not path.is_file():
                raise DataError(f"{path}: missing; the manifest says intrinsics are per frame")
            per = read_intrinsics(path)
            missing = [n for n in names if n not in per]
            if missing:
                raise DataError(f"{path}: no intrinsics for {missing[0]} ({len(missing)} frames missing)")
            cameras = [per[n] for n in names]
        images = folder / manifest["images"].get("folder", "images")
        missing = [n for n in names if not (images / n).is_file()] if check_files else []
        if missing:
            raise DataError(
                f"{images / missing[0]}: missing image listed in poses.txt ({len(missing)} missing in all)"
            )
        seq = cls(folder, manifest, names, poses, cameras)
        if manifest.get("depth") is not None and check_files:
            absent = [n for n in names if not seq.depth_path(n).is_file()]
            if absent:
                raise DataError(
                    f"{seq.depth_path(absent[0])}: missing depth ({len(absent)} frames); the manifest promises depth"
                )
        return seq

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return len(self.names)

    @property
    def region(self) -> str | None:
        return self.manifest.get("region")

    @property
    def condition(self) -> str | None:
        return self.manifest.get("condition")

    def image_path(self, name: str) -> Path:
        return self.folder / self.manifest["images"].get("folder", "images") / name

    def depth_path(self, name: str) -> Path:
        d = self.manifest["depth"]
        ext = ".png" if d["format"] == "png16" else ".npy"
        return self.folder / d.get("folder", "depth") / (Path(name).stem + ext)

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` as uint8 RGB."""
        path = self.image_path(self.names[i])
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(
                f"{path}: unreadable image (missing or corrupt); replace the file or drop that frame"
            )
        return np.ascontiguousarray(bgr[..., ::-1])

    def depth(self, i: int) -> np.ndarray:
        """Frame ``i``'s depth as float32 metres (camera z; 0 = none)."""
        d = self.manifest.get("depth")
        if d is None:
            raise DataError(f"{self.folder}: this sequence has no depth")
        path = self.depth_path(self.names[i])
        if d["format"] == "npy":
            return np.load(path, allow_pickle=False).astype(np.float32)
        q = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if q is None or q.dtype != np.uint16:
            raise DataError(f"{path}: not a 16-bit PNG")
        return q.astype(np.float32) * np.float32(d["scale_m"])

    def _read_timestamps(self) -> np.ndarray | None:
        path = self.folder / "timestamps.txt"
        if not path.is_file():
            return None
        t = {}
        for line in path.read_text(encoding="utf-8").splitlines():
            parts = line.split()
            if len(parts) == 2:
                t[parts[0]] = float(parts[1])
        return np.array([t.get(n, np.nan) for n in self.names])

    def targets(self, name: str | None = None) -> list[TargetRecord] | dict[str, list[TargetRecord]]:
        """Target observations of frame ``name`` (or all, by frame name)."""
        if self._targets is None:
            self._targets = {n: [] for n in self.names}
            path = self.folder / "targets.txt"
            if path.is_file():
                for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                    parts = line.split()
                    if not parts or parts[0].startswith("#"):
                        continue
                    if len(parts) != 8:
                        raise DataError(f"{path}:{lineno}: expected 'name target_id u v lon lat alt visible'")
                    u, v, lon, lat, alt = _numbers(path, lineno, parts[2:7], ("u", "v", "lon", "lat", "alt"))
                    rec = TargetRecord(parts[0], int(parts[1]), u, v, lon, lat, alt, parts[7] == "1")
                    self._targets.setdefault(parts[0], []).append(rec)
        return self._targets if name is None else self._targets.get(name, [])


def find_sequences(root: str | Path) -> list[Path]:
    """Every folder under ``root`` holding a complete manifest (reads manifests only, never images).

    Symlinked folders are followed (a test set is often assembled from links to approach folders;
    ``Path.rglob`` skips them before Python 3.13), each real folder once, so a link cycle ends."""
    out = []
    for m in sorted(_manifests_following_links(Path(root))):
        try:
            if '"uavloc.geoloc_sequence"' in m.read_text(encoding="utf-8") and read_manifest(m.parent):
                out.append(m.parent)
        except DataError:
            continue
    return out


def _manifests_following_links(root: Path) -> list[Path]:
    manifests, seen = [], set()
    for folder, dirs, files in os.walk(root, followlinks=True):
        real = os.path.realpath(folder)
        if real in seen:
            dirs[:] = []  # already walked under another name (or a link back up the tree)
            continue
        seen.add(real)
        if "manifest.json" in files:
            manifests.append(Path(folder) / "manifest.json")
    return manifests
