"""Synthetic segment scenes for tests and benchmarks: objects with known world geometry, seen by an
RGB-D camera along any trajectory, giving the frames a segmenter + depth would give.

Objects are boxes and cylinders (7 labels, like the thesis's classes) on the floor of an indoor
arena; their surfaces are sampled densely once, with outward normals. A frame keeps the points
that face the camera, lie in the depth range and project into the image (no inter-object
occlusion), adds depth noise, and reports the mask centre as the mean pixel of those points. So
partial views shift the observed centroid away from the full object's, the effect the thesis
blames for its x-axis bias. Descriptors: ``"oracle"`` (a per-object random unit vector plus noise,
for a controlled test of matching), ``"eigen"`` (the 7 eigenvalue features of the observed points,
SegMatch's baseline) or any callable on a list of point arrays (e.g. ``SegmentDescriber.describe``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uavloc.geometry import R_BC_FORWARD, PinholeCamera, invert, make_pose, transform_points
from uavloc.segments.eigen_features import eigen_features

from .maps import FrameSegments, descriptor_rotation

__all__ = [
    "SceneObjects",
    "make_arena",
    "observe",
    "describe_frames",
    "orbit_poses",
    "T_BC_FORWARD",
    "SyntheticFlight",
    "make_synthetic_flight",
]

T_BC_FORWARD = make_pose(R_BC_FORWARD, np.zeros(3))


@dataclass
class SceneObjects:
    """Surface samples of every object: ``points`` [N,3], ``normals`` [N,3], ``object_of_point`` [N],
    per object ``labels``, ``centroids`` (of the whole surface) and ``codes`` (oracle descriptors)."""

    points: np.ndarray
    normals: np.ndarray
    object_of_point: np.ndarray
    labels: np.ndarray
    centroids: np.ndarray
    codes: np.ndarray


def _box(rng, centre, size, n):
    """Surface points and normals of an axis-aligned box, area-weighted over its 6 faces."""
    sx, sy, sz = size
    areas = np.array([sy * sz, sy * sz, sx * sz, sx * sz, sx * sy, sx * sy])
    face = rng.choice(6, n, p=areas / areas.sum())
    u = rng.random((n, 3)) - 0.5
    axis = face // 2
    sign = np.where(face % 2 == 0, 1.0, -1.0)
    u[np.arange(n), axis] = 0.5 * sign
    normals = np.zeros((n, 3))
    normals[np.arange(n), axis] = sign
    return centre + u * size, normals


def _cylinder(rng, centre, radius, height, n):
    side = 2 * np.pi * radius * height
    cap = np.pi * radius**2
    is_side = rng.random(n) < side / (side + cap)  # the top cap only (the bottom is on the floor)
    phi = rng.random(n) * 2 * np.pi
    r = np.where(is_side, radius, radius * np.sqrt(rng.random(n)))
    z = np.where(is_side, (rng.random(n) - 0.5) * height, 0.5 * height)
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1) + centre
    normals = np.where(
        is_side[:, None], np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], 1), [0.0, 0.0, 1.0]
    )
    return pts, normals


def make_arena(
    n_objects: int = 24,
    n_labels: int = 7,
    radius_m: tuple[float, float] = (4.5, 6.5),
    size_m: tuple[float, float] = (0.4, 1.4),
    points_per_m2: float = 300.0,
    code_dim: int = 16,
    seed: int = 0,
) -> SceneObjects:
    """Objects on a ring around the arena centre (so a camera flying inside sees them)."""
    rng = np.random.default_rng(seed)
    pts, nrm, obj, labels, cents = [], [], [], [], []
    angles = np.sort(rng.random(n_objects)) * 2 * np.pi + np.linspace(0, 2 * np.pi, n_objects, endpoint=False)
    for i in range(n_objects):
        r = rng.uniform(*radius_m)
        size = rng.uniform(*size_m, 3)
        label = int(rng.integers(n_labels))
        ground = np.array([r * np.cos(angles[i]), r * np.sin(angles[i]), 0.0])
        if label % 2 == 0:
            c = ground + [0, 0, size[2] / 2]
            area = 2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
            p, n = _box(rng, c, size, int(area * points_per_m2) + 50)
        else:
            rad = size[0] / 2
            c = ground + [0, 0, size[2] / 2]
            area = 2 * np.pi * rad * size[2] + np.pi * rad**2
            p, n = _cylinder(rng, c, rad, size[2], int(area * points_per_m2) + 50)
        pts.append(p)
        nrm.append(n)
        obj.append(np.full(len(p), i))
        labels.append(label)
        cents.append(p.mean(0))
    codes = rng.standard_normal((n_objects, code_dim))
    codes /= np.linalg.norm(codes, axis=1, keepdims=True)
    return SceneObjects(np.concatenate(pts), np.concatenate(nrm), np.concatenate(obj), np.asarray(labels),
                        np.asarray(cents), codes)  # fmt: skip


def observe(
    scene: SceneObjects,
    T_wc: np.ndarray,
    camera: PinholeCamera,
    t: float = 0.0,
    depth_range_m: tuple[float, float] = (0.3, 8.0),
    depth_noise: float = 0.01,
    min_points: int = 40,
    label_flip: float = 0.0,
    n_labels: int = 7,
    rng: np.random.Generator | None = None,
) -> FrameSegments:
    """The segments of one frame seen from ``T_wc`` (vectorised over all surface points)."""
    rng = np.random.default_rng(0) if rng is None else rng
    T_cw = invert(T_wc)
    X = transform_points(T_cw, scene.points)  # einsum: no threaded BLAS for N x 3 points
    facing = np.einsum("ij,ij->i", scene.normals, T_wc[:3, 3] - scene.points) > 0
    z = X[:, 2]
    vis = facing & (z > depth_range_m[0]) & (z < depth_range_m[1])
    uv = np.zeros((len(X), 2))
    uv[vis] = X[vis, :2] / z[vis, None] * [camera.fx, camera.fy] + [camera.cx, camera.cy]
    vis &= (
        (uv[:, 0] >= 0) & (uv[:, 0] <= camera.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= camera.height - 1)
    )
    obj = scene.object_of_point[vis]
    counts = np.bincount(obj, minlength=len(scene.labels))
    seen = np.flatnonzero(counts >= min_points)
    keep = np.isin(obj, seen)
    idx = np.flatnonzero(vis)[keep]
    order = np.argsort(scene.object_of_point[idx], kind="stable")
    idx = idx[order]
    Xc = X[idx] * (1.0 + depth_noise * rng.standard_normal(len(idx)))[:, None]  # depth noise along the ray
    offsets = np.r_[0, np.cumsum(counts[seen])]
    centres = (
        np.add.reduceat(uv[idx], offsets[:-1], axis=0) / counts[seen][:, None]
        if len(seen)
        else np.zeros((0, 2))
    )
    labels = scene.labels[seen].copy()
    flip = rng.random(len(seen)) < label_flip
    labels[flip] = rng.integers(n_labels, size=flip.sum())
    if not len(seen):
        return FrameSegments(
            t, np.zeros((0, 3)), np.zeros(1, np.int64), np.zeros(0), np.zeros((0, 2)), T_wc=T_wc
        )
    return FrameSegments(t, Xc, offsets, labels, centres, instance_ids=seen, T_wc=T_wc)


def describe_frames(
    frames: list[FrameSegments],
    scene: SceneObjects,
    kind: str | Callable[[list[np.ndarray]], np.ndarray] = "oracle",
    noise: float = 0.15,
    seed: int = 0,
) -> None:
    """Fill ``frame.descriptors`` in place (see the module docstring for ``kind``)."""
    rng = np.random.default_rng(seed)
    for f in frames:
        if len(f) == 0:
            f.descriptors = np.zeros((0, scene.codes.shape[1] if kind == "oracle" else 7), np.float32)
            continue
        if kind == "oracle":
            d = scene.codes[f.instance_ids] + noise * rng.standard_normal(
                (len(f), scene.codes.shape[1])
            ) / np.sqrt(scene.codes.shape[1])
        elif kind == "eigen":
            d = np.nan_to_num(eigen_features(f.points, f.seg_index, len(f)))
        else:  # world-oriented points (maps.descriptor_rotation) with the frame's reference attitude
            d = kind(f.segments(descriptor_rotation("world", f.T_wc)))
        f.descriptors = np.asarray(d, dtype=np.float32)


def orbit_poses(
    times: np.ndarray, radius_m: float = 1.5, height_m: float = 1.5, period_s: float = 30.0
) -> np.ndarray:
    """``T_wc`` [N,4,4] of a mapping run: the camera circles the arena centre looking outwards."""
    a = 2 * np.pi * np.asarray(times) / period_s
    out = np.zeros((len(a), 4, 4))
    c = np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(len(a), height_m)], 1)
    fwd = np.stack([np.cos(a), np.sin(a), np.zeros(len(a))], 1)
    down = np.array([0.0, 0.0, -1.0])
    right = np.cross(np.broadcast_to(down, fwd.shape), fwd)
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2] = right, np.broadcast_to(down, fwd.shape), fwd
    out[:, :3, 3], out[:, 3, 3] = c, 1.0
    return out


@dataclass
class SyntheticFlight:
    """Everything one synthetic run needs: global map (from a mapping orbit with true poses), the
    query flight's 200 Hz IMU and truth, its 30 Hz frames, the camera and the camera mount."""

    scene: SceneObjects
    global_map: object
    imu: object
    t_imu: np.ndarray
    truth: object
    frames: list
    camera: PinholeCamera
    T_bc: np.ndarray
    mapping_frames: list


def make_synthetic_flight(
    duration_s: float = 20.0,
    frame_rate_hz: float = 30.0,
    descriptor: str | Callable = "oracle",
    seed: int = 0,
    label_flip: float = 0.0,
    imu_noise=None,
    n_objects: int = 24,
) -> SyntheticFlight:
    """A figure-eight flight inside a ring of objects; the map comes from a separate orbit run."""
    from uavloc.geometry import quat_to_matrix
    from uavloc.imu.synthetic import EUROC_ADIS16448, figure_eight_flight, synthesize_imu

    from .maps import build_global_map

    camera = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
    scene = make_arena(n_objects=n_objects, seed=seed)
    rng = np.random.default_rng(seed + 1)
    tm = np.arange(0.0, 30.0, 0.5)
    mapping = [observe(scene, T, camera, t, rng=rng) for t, T in zip(tm, orbit_poses(tm))]
    describe_frames(mapping, scene, descriptor, seed=seed + 2)
    gmap = build_global_map(
        mapping, meta={"descriptor": descriptor if isinstance(descriptor, str) else "model"}
    )
    traj = figure_eight_flight(duration_s)
    imu, truth, _ = synthesize_imu(
        traj, noise=EUROC_ADIS16448 if imu_noise is None else imu_noise, seed=seed + 3
    )
    t_imu = imu.seconds()
    tf = np.arange(0.1, t_imu[-1], 1.0 / frame_rate_hz)
    tr = truth.resample(tf)
    T_wb = np.zeros((len(tf), 4, 4))
    T_wb[:, :3, :3], T_wb[:, :3, 3], T_wb[:, 3, 3] = quat_to_matrix(tr.q), tr.p, 1.0
    frames = [
        observe(scene, T @ T_BC_FORWARD, camera, t, rng=rng, label_flip=label_flip) for t, T in zip(tf, T_wb)
    ]
    describe_frames(frames, scene, descriptor, seed=seed + 4)
    return SyntheticFlight(scene, gmap, imu, t_imu, truth, frames, camera, T_BC_FORWARD.copy(), mapping)
