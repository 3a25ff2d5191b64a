"""Segment maps (papers/002 Sec. 3.7): the global map from mapping runs, the local map of one frame.

A frame's segments (:class:`FrameSegments`) are what the segmenter + depth give: points in the
camera frame, a class label, the 2D centre of the mask, optionally a descriptor and an instance id.

* Global map: every frame of a mapping run is placed with its ground-truth pose ``T_wc``; the
  observations of one object are merged (by instance id when known, else by label and centroid
  distance), the map keeps the merged points (subsampled), their centroid, the mean descriptor,
  the label and the mean 2D centre. Stored as one ``.npz`` with a JSON header.
* Local map: the current frame placed with the EKF-predicted pose; the centroids then carry the
  prediction's error, which the matcher's centroid term and the EKF absorb.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from uavloc.errors import DataError, InputError
from uavloc.geometry import transform_points
from uavloc.io_atomic import atomic_write
from uavloc.segments.segmappy_io import flatten_segments

__all__ = [
    "FrameSegments", "SegmentMap", "LocalMap", "build_global_map", "local_map", "descriptor_rotation",
    "DESCRIPTOR_FRAMES", "MAP_FORMAT",
]  # fmt: skip

MAP_FORMAT = "uavloc-segment-map"
MAP_VERSION = 1


@dataclass
class FrameSegments:
    """Segments of one RGB-D frame at capture time ``t`` (s).

    ``points``/``offsets``: flat camera-frame points, segment s is ``points[offsets[s]:offsets[s+1]]``;
    ``labels`` [S] class ids; ``centres_px`` [S,2] mask centres (pixels); ``descriptors`` [S,D] or None;
    ``instance_ids`` [S] (-1 = unknown; ground truth in synthetic data, used for scoring only);
    ``T_wc`` the frame's reference pose when known (mapping runs, evaluation).
    """

    t: float
    points: np.ndarray
    offsets: np.ndarray
    labels: np.ndarray
    centres_px: np.ndarray
    descriptors: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    T_wc: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        self.offsets = np.asarray(self.offsets, dtype=np.int64)
        s = len(self.offsets) - 1
        self.labels = np.asarray(self.labels, dtype=np.int64).reshape(s)
        self.centres_px = np.asarray(self.centres_px, dtype=np.float64).reshape(s, 2)
        if self.instance_ids is None:
            self.instance_ids = np.full(s, -1, dtype=np.int64)
        self.instance_ids = np.asarray(self.instance_ids, dtype=np.int64).reshape(s)
        if self.descriptors is not None:
            d = np.asarray(self.descriptors, dtype=np.float32)
            self.descriptors = d.reshape(s, -1) if s else d.reshape(0, d.shape[-1] if d.ndim == 2 else 0)
        if self.offsets[0] != 0 or self.offsets[-1] != len(self.points) or np.any(np.diff(self.offsets) <= 0):
            raise InputError(
                "segment offsets must start at 0, end at len(points) and give every segment points"
            )

    @classmethod
    def from_list(cls, t: float, segments: list[np.ndarray], labels, centres_px, **kw) -> FrameSegments:
        if not segments:
            return cls(t, np.zeros((0, 3)), np.zeros(1, np.int64), np.zeros(0), np.zeros((0, 2)), **kw)
        points, offsets = flatten_segments(segments)
        return cls(t, points, offsets, labels, centres_px, **kw)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @property
    def seg_index(self) -> np.ndarray:
        return np.repeat(np.arange(len(self)), np.diff(self.offsets))

    def centroids(self) -> np.ndarray:
        """Mean of each segment's points [S,3] (camera frame), vectorised."""
        if len(self) == 0:
            return np.zeros((0, 3))
        sums = np.add.reduceat(self.points, self.offsets[:-1], axis=0)
        return sums / np.diff(self.offsets)[:, None]

    def segment(self, s: int) -> np.ndarray:
        return self.points[self.offsets[s] : self.offsets[s + 1]]

    def subset(self, keep: np.ndarray) -> FrameSegments:
        """The segments selected by the boolean mask ``keep`` [S], as a frame of their own."""
        keep = np.asarray(keep, dtype=bool).reshape(len(self))
        idx = np.flatnonzero(keep)
        sizes = np.diff(self.offsets)[idx]
        offsets = np.r_[0, np.cumsum(sizes)].astype(np.int64)
        points = self.points[np.repeat(keep, np.diff(self.offsets))]
        desc = None if self.descriptors is None else self.descriptors[idx]
        return FrameSegments(self.t, points, offsets, self.labels[idx], self.centres_px[idx], desc,
                             self.instance_ids[idx], self.T_wc)  # fmt: skip

    def segments(self, R: np.ndarray | None = None) -> list[np.ndarray]:
        """Each segment's points [n, 3]; rotated by ``R`` (3x3) when given, e.g. ``R_wc`` for
        :func:`descriptor_rotation` (the descriptor's frame), camera frame otherwise."""
        if R is None:
            return [self.segment(s) for s in range(len(self))]
        rotated = self.points @ np.asarray(R, dtype=np.float64).T
        return [rotated[self.offsets[s] : self.offsets[s + 1]] for s in range(len(self))]


DESCRIPTOR_FRAMES = ("world", "camera")


def descriptor_rotation(frame: str, R_wc: np.ndarray | None) -> np.ndarray | None:
    """The rotation applied to a frame's camera-frame points before they are described.

    "world": the points take the world's orientation (``R_wc``, the reference pose for mapping runs,
    the EKF's predicted attitude in flight). SegMap grids are built z-up and aligned about the
    vertical (``uavloc.segments.preprocess``), as its training segments are, so only then is a
    descriptor the same for the same object seen from another heading. "camera": raw camera-frame
    points (a descriptor model trained on camera-frame segments).
    """
    if frame not in DESCRIPTOR_FRAMES:
        raise InputError(f"descriptor frame {frame!r}: choose one of {', '.join(DESCRIPTOR_FRAMES)}")
    if frame == "camera":
        return None
    if R_wc is None:
        raise InputError(
            "describing segments in the world frame needs the frame's attitude (T_wc); "
            "give mapping frames their poses, or use descriptor frame 'camera'"
        )
    return np.asarray(R_wc, dtype=np.float64)[:3, :3]


@dataclass
class SegmentMap:
    """Segments with world centroids: the global (prior) map, or one frame's local map."""

    ids: np.ndarray
    descriptors: np.ndarray
    centroids: np.ndarray
    labels: np.ndarray
    centres_px: np.ndarray
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    offsets: np.ndarray | None = None
    n_observations: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.ids)
        self.ids = np.asarray(self.ids, dtype=np.int64)
        self.descriptors = np.asarray(self.descriptors, dtype=np.float32).reshape(n, -1)
        self.centroids = np.asarray(self.centroids, dtype=np.float64).reshape(n, 3)
        self.labels = np.asarray(self.labels, dtype=np.int64).reshape(n)
        self.centres_px = np.asarray(self.centres_px, dtype=np.float64).reshape(n, 2)
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        if self.offsets is None:
            self.offsets = np.zeros(n + 1, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=np.int64)
        if self.n_observations is None:
            self.n_observations = np.ones(n, dtype=np.int64)
        self.n_observations = np.asarray(self.n_observations, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def descriptor_dim(self) -> int:
        return int(self.descriptors.shape[1])

    def segment_points(self, i: int) -> np.ndarray:
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def save(self, path: str | os.PathLike) -> Path:
        """One ``.npz`` (atomic) with a JSON header naming the format, version, units and frame."""
        header = {"format": MAP_FORMAT, "version": MAP_VERSION, "units": "m", "frame": "world", **self.meta}
        path = Path(path)
        with atomic_write(path, "wb") as handle:
            np.savez_compressed(
                handle, header=np.array(json.dumps(header)), ids=self.ids, descriptors=self.descriptors,
                centroids=self.centroids, labels=self.labels, centres_px=self.centres_px, points=self.points,
                offsets=self.offsets, n_observations=self.n_observations,
            )  # fmt: skip
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> SegmentMap:
        path = Path(path)
        if not path.is_file():
            raise DataError(f"{path}: no such segment map; build one with `uavloc build-map`")
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                arrays = {k: z[k] for k in z.files if k != "header"}
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(
                f"{path}: not a segment map .npz ({exc}); build one with `uavloc build-map`"
            ) from None
        if header.get("format") != MAP_FORMAT:
            raise DataError(f"{path}: format {header.get('format')!r}, expected {MAP_FORMAT!r}")
        if int(header.get("version", 0)) > MAP_VERSION:
            raise DataError(
                f"{path}: map version {header['version']} is newer than this uavloc reads ({MAP_VERSION})"
            )
        meta = {k: v for k, v in header.items() if k not in ("format", "version", "units", "frame")}
        return cls(meta=meta, **arrays)


@dataclass
class LocalMap:
    """One frame's segments placed with a (predicted) pose: world centroids plus what matching needs."""

    frame: FrameSegments
    T_wc: np.ndarray
    centroids_c: np.ndarray
    centroids_w: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.centroids_c)


def local_map(frame: FrameSegments, T_wc: np.ndarray) -> LocalMap:
    """Place a frame's segments in the world with ``T_wc`` (the EKF prediction, camera -> world)."""
    if frame.descriptors is None:
        raise InputError(
            "the frame's segments have no descriptors; describe them before building the local map"
        )
    c = frame.centroids()
    return LocalMap(frame, T_wc, c, transform_points(T_wc, c), frame.descriptors)


def build_global_map(
    frames: list[FrameSegments],
    merge_radius_m: float = 0.5,
    max_points: int = 2000,
    seed: int = 0,
    meta: dict | None = None,
) -> SegmentMap:
    """Merge the segments of mapping frames (each with ``T_wc``) into one global map.

    Observations with the same known instance id merge; the rest merge into the nearest map segment
    of the same label whose centroid is within ``merge_radius_m``, else start a new one. Centroids
    are recomputed from all merged points; descriptors are the mean of the observations'.
    """
    rng = np.random.default_rng(seed)
    seg_points: list[list[np.ndarray]] = []
    desc_sum: list[np.ndarray] = []
    centre_sum: list[np.ndarray] = []
    labels: list[int] = []
    inst: list[int] = []
    count: list[int] = []
    centroid: list[np.ndarray] = []
    by_instance: dict[int, int] = {}
    for f, frame in enumerate(frames):
        if frame.T_wc is None:
            raise InputError(
                f"mapping frame {f} (t={frame.t:.3f} s) has no T_wc; the global map needs reference poses"
            )
        if frame.descriptors is None:
            raise InputError(f"mapping frame {f} has no descriptors; describe its segments first")
        world = transform_points(frame.T_wc, frame.points)
        for s in range(len(frame)):
            pts = world[frame.offsets[s] : frame.offsets[s + 1]]
            c = pts.mean(0)
            iid, lab = int(frame.instance_ids[s]), int(frame.labels[s])
            j = by_instance.get(iid) if iid >= 0 else None
            if j is None and iid < 0 and centroid:
                cs = np.asarray(centroid)
                d = np.linalg.norm(cs - c, axis=1)
                d[np.asarray(labels) != lab] = np.inf
                if d.min() <= merge_radius_m:
                    j = int(np.argmin(d))
            if j is None:
                j = len(labels)
                seg_points.append([])
                desc_sum.append(np.zeros(frame.descriptors.shape[1]))
                centre_sum.append(np.zeros(2))
                labels.append(lab)
                inst.append(iid)
                count.append(0)
                centroid.append(c)
                if iid >= 0:
                    by_instance[iid] = j
            seg_points[j].append(pts)
            desc_sum[j] += frame.descriptors[s]
            centre_sum[j] += frame.centres_px[s]
            count[j] += 1
            allp = np.concatenate(seg_points[j])
            if len(allp) > max_points:  # keep a uniform subsample so memory stays bounded
                allp = allp[rng.choice(len(allp), max_points, replace=False)]
            seg_points[j] = [allp]
            centroid[j] = allp.mean(0)
    if not labels:
        raise InputError("the mapping frames hold no segments; nothing to build a map from")
    pts = [p[0] for p in seg_points]
    points, offsets = flatten_segments(pts)
    n = np.asarray(count)
    ids = np.asarray([i if i >= 0 else 1_000_000 + j for j, i in enumerate(inst)])
    return SegmentMap(
        ids=ids, descriptors=np.asarray(desc_sum) / n[:, None], centroids=np.asarray(centroid),
        labels=np.asarray(labels), centres_px=np.asarray(centre_sum) / n[:, None], points=points,
        offsets=offsets, n_observations=n, meta=dict(meta or {}),
    )  # fmt: skip


def centroid_tree(map_: SegmentMap) -> cKDTree:
    """A KD-tree over the map's world centroids (for spatial look-ups)."""
    return cKDTree(map_.centroids)
