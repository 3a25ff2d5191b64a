"""The map's building structure (walls, floor, ceiling) as one surface, and a frame's structure
points aligned to it: a translation with the covariance of the surfaces it saw.

Why not as segments: the segmenter cuts walls and floors differently from view to view, so the map
holds many overlapping structure segments whose centroids are views' centroids, not landmarks. The
descriptor matcher then rarely pairs them, and the shape check rejects the pairs it makes (the
nearest map point lies on another, overlapping structure segment). In the benchmark rooms these
are most of the segments seen (docs/navigation.md, "Structure"). Merged into one cloud with
normals, they still pin the camera: a point-to-plane fit of the frame's structure points moves it
along the normals they saw and not along the surfaces, and the covariance says so (one wall: one
direction; a corner of two walls and the floor: all three).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from uavloc.segments.preprocess import segment_means

from .maps import SegmentMap

__all__ = ["StructureFit", "StructureLayer", "point_normals"]


def point_normals(
    points: np.ndarray, k: int = 20, max_curvature: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals [n, 3] of a point cloud (the least-variance axis of each point's k neighbours)
    and whether each neighbourhood is a flat patch: surface variation ``l0 / (l0 + l1 + l2)`` at
    most ``max_curvature`` (an edge, a corner or a blob has no one normal) and not a line."""
    k = int(min(k, len(points)))
    if k < 3:
        return np.tile([0.0, 0.0, 1.0], (len(points), 1)), np.zeros(len(points), dtype=bool)
    _, nn = cKDTree(points).query(points, k=k)
    nb = points[nn] - points[nn].mean(axis=1, keepdims=True)  # [n, k, 3]
    cov = np.einsum("nki,nkj->nij", nb, nb)
    val, vec = np.linalg.eigh(cov)  # ascending eigenvalues: column 0 is the normal
    flat = val[:, 0] <= max_curvature * np.maximum(val.sum(axis=1), 1e-12)
    # a row of points (a far scan line, the edge of a view) has no normal either: its two small
    # axes are both "least variance", and the one picked may point anywhere across the line
    flat &= val[:, 1] >= 0.1 * val[:, 2]
    return vec[:, :, 0], flat


@dataclass
class StructureFit:
    """One frame's structure points aligned to the map's structure: world ``offset`` [3] that moves
    them from their predicted placement onto the surfaces, ``information`` [3, 3] (1/3 along a
    direction the fit pins fully, 0 along one it cannot see: `StructureLayer.align`), their
    ``overlap`` (fraction that landed within the bound) and how many landed."""

    offset: np.ndarray
    information: np.ndarray
    overlap: float
    n_points: int

    def covariance(self, sigma_m: float, min_information: float) -> np.ndarray:
        """The offset's covariance: ``sigma_m^2`` along a direction as constrained as an isotropic
        object's (information 1/3), growing as ``1 / information`` towards the unconstrained ones
        (a wall seen alone: its plane), capped at ``min_information``."""
        w, v = np.linalg.eigh(0.5 * (self.information + self.information.T))
        w = np.maximum(3.0 * w, min_information)
        return (v / w) @ v.T * sigma_m**2


class StructureLayer:
    """The points of the map segments whose label is a structure label, averaged per voxel and kept
    where they form flat patches, with their normals and a KD-tree; aligns a frame's structure
    points to them."""

    def __init__(
        self,
        global_map: SegmentMap,
        labels: tuple[int, ...],
        voxel_m: float = 0.05,
        normal_k: int = 20,
        max_curvature: float = 0.15,
    ):
        seg = np.repeat(np.arange(len(global_map)), np.diff(global_map.offsets))
        pts = global_map.points[np.isin(global_map.labels[seg], np.asarray(labels, dtype=np.int64))]
        if len(pts) and voxel_m > 0:  # voxel means: overlapping segments repeat the same (noisy) surfaces
            cells, inv = np.unique(np.floor(pts / voxel_m).astype(np.int64), axis=0, return_inverse=True)
            pts, _ = segment_means(pts, inv.reshape(-1), len(cells))
        if len(pts):  # only flat neighbourhoods carry a plane to fit to
            normals, flat = point_normals(pts, normal_k, max_curvature)
            pts, normals = pts[flat], normals[flat]
        else:
            normals = np.zeros((0, 3))
        self.points = pts
        self.normals = normals
        self._tree = cKDTree(pts) if len(pts) else None
        # a point is on the surface when its nearest map point is no farther than this *along* the
        # surface: beyond the edge of what was mapped (a ceiling the mapping flight never saw) the
        # nearest point is an edge point, and its plane would pull the fit the wrong way
        self.max_lateral_m = 2.0 * voxel_m if voxel_m > 0 else 0.1

    def __len__(self) -> int:
        return len(self.points)

    def align(
        self,
        points_w: np.ndarray,
        iterations: int,
        max_nn_m: float,
        probe_m: float = 0.15,
        weights: np.ndarray | None = None,
        probe_iterations: int | None = None,
    ) -> StructureFit | None:
        """Point-to-plane, translation-only fit of ``points_w`` (placed with the predicted pose),
        each point weighted by ``weights`` (e.g. the inverse variance of its depth; default equal);
        the first iteration searches 4x ``max_nn_m``. None when the layer is empty or nothing landed.

        The information is measured, not assumed: the fit is restarted ``probe_m`` to either side of
        its result along each principal direction, and a direction counts as far as both restarts
        come back (1: to the same point; 0: each stays where it started, as along a wall). Why not
        ``mean n n^T`` of the normals: on far, noisy depth the surfaces are thick and the normals
        scatter, so that mean claims every direction is pinned while the fit barely moves along
        some; each frame then repeats "where the prediction put it" 30 times a second and the filter
        grows sure of its own error (room 0 of the benchmark, docs/navigation.md "Structure")."""
        if self._tree is None or len(points_w) == 0:
            return None
        w = np.ones(len(points_w)) if weights is None else np.asarray(weights, dtype=np.float64)
        probe_iterations = iterations if probe_iterations is None else probe_iterations
        start = self._fit(points_w, w, np.zeros(3), iterations, max_nn_m, wide_first=True)
        if start is None:
            return None
        offset, directions, facing = start
        come_back = np.zeros(3)
        for k, v in enumerate(directions.T):
            ends = [self._fit(points_w, w, offset + sign * probe_m * v, probe_iterations, max_nn_m, wide_first=False)
                    for sign in (1.0, -1.0)]  # fmt: skip
            if ends[0] is not None and ends[1] is not None:
                gap = abs(float((ends[0][0] - ends[1][0]) @ v))
                come_back[k] = np.clip(1.0 - gap / (2.0 * probe_m), 0.0, 1.0)
        ok, _, _ = self._on_surface(points_w + offset, max_nn_m)
        # and at most the share of the points whose surfaces face that way (a few floor points at the
        # foot of the walls pull back along z, but say little about it)
        info = (directions * (come_back**2 * np.minimum(facing, 1.0 / 3.0))) @ directions.T
        return StructureFit(offset, info, float(ok.mean()), int(ok.sum()))

    def _fit(self, points_w, weights, offset, iterations, max_nn_m, wide_first):
        """Gauss-Newton point-to-plane steps from ``offset``: (offset, principal directions, the
        weighted mean of ``(n . v)^2`` along each) or None."""
        offset = np.asarray(offset, dtype=np.float64).copy()
        v = np.eye(3)
        for it in range(max(1, iterations)):
            ok, n, r = self._on_surface(
                points_w + offset, max_nn_m * (4.0 if wide_first and it == 0 else 1.0)
            )
            if ok.sum() < 3:
                return None
            wn = n * weights[ok, None]
            w, v = np.linalg.eigh(wn.T @ n)
            keep = w > 1e-3 * max(w[-1], 1e-12)  # no step along directions no surface constrains
            step = (v[:, keep] / w[keep]) @ (v[:, keep].T @ (wn.T @ r))
            offset = offset + step
            if float(step @ step) < 1e-6:  # converged (< 1 mm): the same neighbours again
                break
        return offset, v, w / max(float(weights[ok].sum()), 1e-12)

    def _on_surface(self, pts: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Which points have a surface point within ``bound`` (and within ``max_lateral_m`` along it);
        for those, the surface normal and the signed distance to the surface along it."""
        d, nn = self._tree.query(pts, distance_upper_bound=bound)
        ok = np.isfinite(d)
        n = self.normals[nn[ok]]
        r = np.einsum("ij,ij->i", self.points[nn[ok]] - pts[ok], n)
        lateral = np.sqrt(np.maximum(d[ok] ** 2 - r**2, 0.0))
        on = lateral <= self.max_lateral_m
        ok[ok] = on
        return ok, n[on], r[on]
