"""Real segments from one depth image: depth -> points -> drop dominant planes -> Euclidean clusters.

Readers for the two real frames in ``../shared/data/rgbd_frames``:

- TUM RGB-D ``TUM_depth.png``: uint16, metres = value / 5000, 0 = no depth; Kinect intrinsics
  fx = fy = 525, cx = 319.5, cy = 239.5 (`TUM_K`).
- NYU Depth v2 ``NYU_depth.pgm``: raw Kinect *disparity*, 16 bit, stored little-endian although
  the PGM header says 65535 (Open3D swaps the bytes of the standard big-endian read); metres =
  351.3 / (1092.5 - d), no depth where that is <= 0 (2047 marks a missing reading). Depth-camera
  intrinsics from the NYU toolbox (`NYU_DEPTH_K`).

Points are in the OpenCV camera frame (x right, y down, z forward; pixel centres at integer
coordinates). The segmenter removes up to ``n_planes`` dominant planes by RANSAC, voxel-
downsamples what is left and splits it into connected components of a radius graph
(scipy cKDTree + csgraph). Everything is vectorised over points; RANSAC scores all its
hypotheses at once.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from uavloc.errors import MissingFileError
from uavloc.segments.segmappy_io import SegmentSet, offsets_from_counts

TUM_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
TUM_DEPTH_SCALE = 5000.0
NYU_DEPTH_K = np.array(
    [
        [5.8262448167737955e02, 0.0, 3.1304475870804731e02],
        [0.0, 5.8269103270988637e02, 2.3844389626620386e02],
        [0.0, 0.0, 1.0],
    ]
)


def read_depth_png(path: str | os.PathLike, depth_scale: float = TUM_DEPTH_SCALE) -> np.ndarray:
    """16-bit depth PNG -> float32 metres [H, W] (0 = no depth)."""
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise MissingFileError(f"{path}: cannot read the depth image; fix: check the path")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise ValueError(
            f"{path}: expected a single-channel 16-bit PNG, got {raw.dtype} {raw.shape}; fix: pass a depth PNG"
        )
    return (raw.astype(np.float32) / np.float32(depth_scale)).astype(np.float32)


def read_pgm_u16(path: str | os.PathLike, byteorder: str = "<") -> np.ndarray:
    """Raw 16-bit binary PGM (P5) as uint16 [H, W], with an explicit byte order ('<' or '>')."""
    data = Path(path).read_bytes()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval, separated by whitespace (and comments)
        while data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    pos += 1  # the single whitespace byte before the pixels
    if fields[0] != b"P5" or int(fields[3]) < 256:
        raise ValueError(
            f"{path}: not a 16-bit binary PGM (magic {fields[0]!r}, maxval {fields[3]!r}); fix: pass a P5 file"
        )
    width, height = int(fields[1]), int(fields[2])
    pixels = np.frombuffer(data, dtype=f"{byteorder}u2", count=width * height, offset=pos)
    return pixels.reshape(height, width).astype(np.uint16)


def read_nyu_depth(path: str | os.PathLike) -> np.ndarray:
    """NYU raw disparity PGM -> float32 metres [H, W] (0 = no depth)."""
    disparity = read_pgm_u16(path, "<").astype(np.float64)
    depth = 351.3 / (1092.5 - disparity)
    return np.where(depth > 0, depth, 0.0).astype(np.float32)


def depth_to_points(
    depth: np.ndarray, K: np.ndarray, stride: int = 1, max_depth_m: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image: (points [N, 3] float64 camera frame, pixels [N, 2] (u, v)).

    ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy`` for every ``stride``-th pixel with finite
    z > 0 (and z <= max_depth_m when given).
    """
    depth = np.asarray(depth, dtype=np.float64)
    v, u = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
    z = depth[v, u]
    ok = np.isfinite(z) & (z > 0)
    if max_depth_m is not None:
        ok &= z <= max_depth_m
    u, v, z = u[ok].astype(np.float64), v[ok].astype(np.float64), z[ok]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    points = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
    return points, np.stack([u, v], axis=1)


def voxel_downsample(points: np.ndarray, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroid of the points in every occupied voxel: (centroids [M, 3], voxel of each point [N])."""
    keys = np.floor(points / voxel_m).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.stack([np.bincount(inverse, weights=points[:, a], minlength=len(counts)) for a in range(3)], 1)
    return sums / counts[:, None], inverse


def fit_plane_ransac(
    points: np.ndarray,
    rng: np.random.Generator,
    threshold_m: float = 0.02,
    iterations: int = 1000,
    score_points: int = 4096,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Dominant plane n.x + d = 0 (unit n): (n [3], d, inlier mask [N]).

    All hypotheses are scored at once on a random subset; the best is refit by least squares
    (SVD) to its inliers on the full cloud, which are then recomputed.
    """
    tri = points[rng.integers(len(points), size=(iterations, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normals, axis=1)
    valid = norm > 1e-12
    normals = normals[valid] / norm[valid, None]
    offsets = -np.einsum("ij,ij->i", normals, tri[valid, 0])
    subset = points[rng.integers(len(points), size=min(score_points, len(points)))]
    scores = (np.abs(subset @ normals.T + offsets) < threshold_m).sum(axis=0)
    best = int(np.argmax(scores))
    n, d = normals[best], offsets[best]
    for _ in range(2):  # refit on the inliers of the current plane
        inliers = np.abs(points @ n + d) < threshold_m
        if inliers.sum() < 3:
            break
        centre = points[inliers].mean(axis=0)
        n = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][-1]
        d = -float(n @ centre)
    return n, float(d), np.abs(points @ n + d) < threshold_m


@dataclass(frozen=True)
class SegmenterConfig:
    """Settings of `segment_points` (metres)."""

    n_planes: int = 5
    plane_threshold_m: float = 0.03
    min_plane_fraction: float = 0.05  # a "dominant" plane holds at least this share of the cloud
    voxel_m: float = 0.02
    cluster_radius_m: float = 0.05
    min_points: int = 100  # per segment, counted in downsampled points
    max_points: int = 50_000


def segment_points(
    points: np.ndarray, config: SegmenterConfig = SegmenterConfig(), seed: int = 0
) -> tuple[SegmentSet, list[tuple[np.ndarray, float]]]:
    """Split a cloud into segments: remove dominant planes, downsample, cluster.

    Returns (segments as a `SegmentSet` of downsampled points, largest first, segment_ids 0..S-1,
    duplicate_id 0, positions = centroids; the removed planes as (n, d) pairs).
    """
    rng = np.random.default_rng(seed)
    remaining = np.asarray(points, dtype=np.float64)
    planes = []
    for _ in range(config.n_planes):  # a few planes, each a vectorised RANSAC
        if len(remaining) < 3:
            break
        n, d, inliers = fit_plane_ransac(remaining, rng, config.plane_threshold_m)
        if inliers.sum() < config.min_plane_fraction * len(points):
            break
        planes.append((n, d))
        remaining = remaining[~inliers]
    centroids, _ = voxel_downsample(remaining, config.voxel_m) if len(remaining) else (np.zeros((0, 3)), None)
    if len(centroids) == 0:
        empty = SegmentSet(
            np.zeros((0, 3)), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
        )
        return empty, planes
    pairs = cKDTree(centroids).query_pairs(config.cluster_radius_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(centroids),) * 2)
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    good = (sizes >= config.min_points) & (sizes <= config.max_points)
    order = np.argsort(-sizes[good], kind="stable")
    rank = np.full(len(sizes), -1)
    rank[np.flatnonzero(good)[order]] = np.arange(good.sum())
    seg_of_point = rank[label]
    keep = seg_of_point >= 0
    sort = np.argsort(seg_of_point[keep], kind="stable")
    seg_points = centroids[keep][sort]
    counts = np.bincount(seg_of_point[keep], minlength=int(good.sum()))
    offsets = offsets_from_counts(counts)
    ids = np.arange(len(counts), dtype=np.int64)
    index = np.repeat(ids, counts)
    sums = np.stack(
        [np.bincount(index, weights=seg_points[:, a], minlength=len(counts)) for a in range(3)], 1
    )
    seg = SegmentSet(
        points=seg_points,
        offsets=offsets,
        segment_ids=ids,
        duplicate_ids=np.zeros_like(ids),
        positions=sums / np.maximum(counts, 1)[:, None],
    )
    return seg, planes


def segment_depth_image(
    depth: np.ndarray,
    K: np.ndarray,
    config: SegmenterConfig = SegmenterConfig(),
    max_depth_m: float | None = 6.0,
    seed: int = 0,
) -> tuple[SegmentSet, list[tuple[np.ndarray, float]]]:
    """Depth image [H, W] metres + intrinsics -> (segments in the camera frame, removed planes)."""
    points, _ = depth_to_points(depth, K, max_depth_m=max_depth_m)
    return segment_points(points, config, seed)
