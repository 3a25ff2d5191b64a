"""Descriptors of point-cloud segments with an exported SegMap model, and neighbour retrieval.

The grid preparation (PCA alignment, fit scaling, centring) is read from the model's metadata, so
the runtime voxelises exactly as the network was trained.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from uavloc.errors import InputError
from uavloc.model import OnnxModel, load
from uavloc.segments.preprocess import align_to_principal_axis, voxelize
from uavloc.segments.segmappy_io import SegmentSet, flatten_segments, seg_index_from_offsets

FAMILY = "segmap"


class SegmentDescriber:
    """Computes descriptors [S, D] for batches of segments with a ``segmap`` ONNX model."""

    def __init__(
        self, model: str | os.PathLike | OnnxModel, batch_size: int = 256, intra_op_threads: int | None = None
    ):
        self.model = (
            model
            if isinstance(model, OnnxModel)
            else load(model, family=FAMILY, intra_op_threads=intra_op_threads)
        )
        if self.model.family != FAMILY:
            raise InputError(f"{self.model.path}: a '{self.model.family}' model cannot describe segments")
        prep = self.model.metadata.preprocessing
        self.voxels = tuple(int(v) for v in prep.get("voxels", (32, 32, 16)))
        self.align = prep.get("align", "pca_z") == "pca_z"
        self.center = str(prep.get("center", "mean"))
        extent = prep.get("min_extent_m", 0.1)  # one floor for all axes, or one per axis
        self.min_extent_m = float(extent) if np.isscalar(extent) else tuple(float(e) for e in extent)
        self.batch_size = int(batch_size)
        if self.batch_size < 1:
            raise InputError(f"batch_size={batch_size}: must be >= 1")

    @property
    def descriptor_dim(self) -> int:
        return int(self.model.metadata.outputs[0].shape[-1])

    def prepare(self, points: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Voxel grids [B,1,X,Y,Z] and scales [B,3] of segments given flat (points, offsets)."""
        seg_index = seg_index_from_offsets(offsets)
        n = len(offsets) - 1
        if self.align:
            points, _ = align_to_principal_axis(points, seg_index, n)
        grids, scales = voxelize(points, seg_index, n, self.voxels, self.min_extent_m, self.center)
        return grids[:, None], scales

    def describe(self, segments: SegmentSet | Sequence[np.ndarray]) -> np.ndarray:
        """Descriptors of every segment, in order; segments are [n_i, 3] metric points (any frame)."""
        if isinstance(segments, SegmentSet):
            points, offsets = segments.points, segments.offsets
        else:
            points, offsets = flatten_segments(list(segments))
        points = np.asarray(points, dtype=np.float64)
        counts = np.diff(offsets)
        if len(counts) == 0:
            return np.zeros((0, self.descriptor_dim), dtype=np.float32)
        if np.any(counts == 0):
            raise InputError(
                f"segment {int(np.flatnonzero(counts == 0)[0])} has no points; drop empty segments first"
            )
        if not np.all(np.isfinite(points)):
            raise InputError("segment points contain NaN or Inf; filter invalid depth before describing")
        out = []
        for start in range(0, len(counts), self.batch_size):
            stop = min(start + self.batch_size, len(counts))
            lo, hi = offsets[start], offsets[stop]
            grids, scales = self.prepare(points[lo:hi], offsets[start : stop + 1] - lo)
            out.append(self.model.run(voxels=grids, scales=scales)["descriptor"])
        return np.concatenate(out).astype(np.float32, copy=False)


class DescriptorIndex:
    """A KD-tree over map descriptors; ``query`` returns the k nearest map entries of each query."""

    def __init__(self, descriptors: np.ndarray, ids: np.ndarray | None = None):
        descriptors = np.asarray(descriptors, dtype=np.float64)
        if descriptors.ndim != 2 or len(descriptors) == 0:
            raise InputError(f"descriptors must be a non-empty [N, D] array, got shape {descriptors.shape}")
        self.ids = np.arange(len(descriptors)) if ids is None else np.asarray(ids)
        if self.ids.shape != (len(descriptors),):
            raise InputError(f"ids must have shape ({len(descriptors)},), got {self.ids.shape}")
        self.dim = descriptors.shape[1]
        self.tree = cKDTree(descriptors)

    def __len__(self) -> int:
        return self.tree.n

    def query(self, descriptors: np.ndarray, k: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distances [Q,k], map indices [Q,k], map ids [Q,k]) of the k nearest neighbours."""
        descriptors = np.asarray(descriptors, dtype=np.float64)
        if descriptors.ndim != 2 or descriptors.shape[1] != self.dim:
            raise InputError(f"query descriptors must be [Q, {self.dim}], got shape {descriptors.shape}")
        k = int(min(k, len(self)))
        distances, index = self.tree.query(descriptors, k=k)
        distances, index = distances.reshape(len(descriptors), k), index.reshape(len(descriptors), k)
        return distances, index, self.ids[index]
