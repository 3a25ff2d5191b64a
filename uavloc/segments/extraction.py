"""Segments from instance masks + depth: mask -> coloured point cloud -> world frame (papers/002 3.5).

Per instance (score >= ``score_threshold``, class not in ``drop_classes`` -- the thesis drops
'People' as dynamic): the mask pixels with valid depth are back-projected with the pinhole
intrinsics (OpenCV frame, pixel centres at integer coordinates), moved to the world with ``T_wc``,
dropped when fewer than ``min_points`` raw points remain (thesis: 900), then voxel-downsampled in
the *world* frame (thesis: 0.05 m; voxel centroid, mean colour), so that segments of successive
frames share one grid. Everything is vectorised over instances and pixels: one ``nonzero`` over the
stacked masks, one back-projection, one keyed ``unique`` for the voxels of all instances.

Output: a list of `Segment` per frame; `segments_to_set` / `write_segments` store a list of them in
the segmappy layout (``uavloc.segments.segmappy_io``): points in ``segments_database.csv``, world
centroids in ``positions_database.csv``, class indices in ``labels_database.csv``, and timestamp,
score, 2D mask centre, frame index and raw point count as named features in
``features_database.csv``; the per-point colours go to ``colours_database.csv`` (same row order as
the segments file; segmappy ignores it).

Label convention: ``labels`` are 0-based indices into ``class_names`` (no background entry;
torchvision's 1-based labels are converted by the runtime segmenter before calling).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import InputError, MissingFileError
from uavloc.io_atomic import atomic_text_file
from uavloc.segments import extraction_kernels
from uavloc.segments.segmappy_io import SegmentSet, make_manifest, offsets_from_counts, write_segment_set

COLOURS_FILE = "colours_database.csv"
FEATURE_NAMES = ("timestamp_s", "score", "centre_u_px", "centre_v_px", "frame_index", "n_raw_points")

# Label palette of the thesis's seven classes (Fig. 3.9 colours segments by label); others cycle.
LABEL_PALETTE = np.array(
    [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 190],
    ],
    dtype=np.uint8,
)


@dataclass(frozen=True)
class ExtractionConfig:
    """Settings of `extract_segments` (metres; thesis values as defaults)."""

    score_threshold: float = 0.5
    min_points: int = 900  # raw back-projected points of one instance, before downsampling
    voxel_m: float = 0.05  # 0 or None = no downsampling
    drop_classes: tuple[str, ...] = ("people", "person")  # case-insensitive class names
    min_depth_m: float = 0.1
    max_depth_m: float = 10.0
    colour_mode: str = "rgb"  # "rgb": the image colour; "label": the class palette (thesis Fig. 3.9)
    # Back-project every n-th pixel in u and v (1 = all, the thesis). With 5 cm voxels a 640x480
    # pixel covers under 1 cm at 4 m, so 2 keeps nearly every voxel at a quarter of the points
    # (benchmarks/maskrcnn_extraction.py); min_points and n_raw_points count stride^2 per sample.
    pixel_stride: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.pixel_stride, int | np.integer) or self.pixel_stride < 1:
            raise InputError(f"pixel_stride={self.pixel_stride}: must be an integer >= 1 (1 = every pixel)")

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> ExtractionConfig:
        """Build from a plain dict (e.g. a YAML block); unknown keys are a one-line error."""
        d = dict(d or {})
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"unknown extraction setting(s) {unknown}; known: {sorted(known)}")
        if "drop_classes" in d:
            d["drop_classes"] = tuple(d["drop_classes"])
        return cls(**d)


@dataclass
class Segment:
    """One extracted instance; coordinates in metres, world frame."""

    points_world: np.ndarray  # [n, 3] float64, voxel centroids
    colours: np.ndarray  # [n, 3] uint8 RGB, mean colour of each voxel
    label: int  # 0-based index into class_names
    label_name: str
    score: float
    centroid_world: np.ndarray  # [3] mean of the raw points (before downsampling)
    centre_px: np.ndarray  # [2] (u, v) mean pixel of the whole mask
    n_raw_points: int
    instance: int  # row of the instance in the masks given
    timestamp_s: float = 0.0
    frame_index: int = -1
    extra: dict[str, Any] = field(default_factory=dict)


def _check_inputs(masks, labels, scores, depth_m, K, T_wc, rgb):
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise InputError(f"depth_m must be an HxW array in metres, got shape {depth.shape}")
    h, w = depth.shape
    masks = np.asarray(masks)
    if masks.ndim == 4 and masks.shape[1] == 1:  # torchvision / ONNX layout [K, 1, H, W]
        masks = masks[:, 0]
    if masks.ndim != 3 or masks.shape[1:] != (h, w):
        raise InputError(f"masks must be [K, {h}, {w}] like the depth image, got shape {masks.shape}")
    if masks.dtype != bool:
        masks = masks > 0.5  # probabilities (Mask R-CNN's pasted masks) -> binary
    n = masks.shape[0]
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    scores = np.ones(n) if scores is None else np.asarray(scores, dtype=np.float64).reshape(-1)
    if labels.shape != (n,) or scores.shape != (n,):
        raise InputError(
            f"labels and scores must have one entry per mask ({n}), got {labels.shape}, {scores.shape}"
        )
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"K must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0, got {K.tolist()}")
    T_wc = np.asarray(T_wc, dtype=np.float64)
    if T_wc.shape != (4, 4) or not np.all(np.isfinite(T_wc)):
        raise InputError(f"T_wc must be a finite 4x4 camera-to-world pose, got shape {T_wc.shape}")
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != (h, w, 3):
            raise InputError(f"rgb must be [{h}, {w}, 3] uint8 like the depth image, got {rgb.shape}")
    return masks, labels, scores, depth, K, T_wc, rgb


def mask_centres(masks: np.ndarray) -> np.ndarray:
    """(u, v) mean pixel of every mask [K, 2] (NaN for an empty mask), without a pixel loop."""
    masks = np.asarray(masks, dtype=bool)
    n, h, w = masks.shape
    area = masks.sum(axis=(1, 2)).astype(np.float64)
    u = masks.sum(axis=1) @ np.arange(w, dtype=np.float64)
    v = masks.sum(axis=2) @ np.arange(h, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.stack([u / area, v / area], axis=1) if n else np.zeros((0, 2))


def _voxel_keys(seg: np.ndarray, points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One int64 key per (segment, voxel) pair, ordered segment-major (falls back to row codes)."""
    cells = np.floor(points / voxel_m).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    if float(seg.max() + 1) * float(np.prod(extent.astype(np.float64))) < 2.0**62:
        return ((seg * extent[0] + cells[:, 0]) * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]
    _, codes = np.unique(np.column_stack([seg, cells]), axis=0, return_inverse=True)
    return codes.reshape(-1)


def _voxels_numpy(masks, step, depth, K, T_wc, rgb, palette, config):
    """The numpy path of `extract_segments` over the kept masks: which are big enough, their 2D
    centres, raw centroids and counts, and the voxel points, colours (float) and segment of each."""
    n_seg = len(masks)
    # one nonzero over the stacked masks: every (sampled) mask pixel, its instance and (u, v)
    seg, v, u = np.nonzero(masks[:, ::step, ::step])
    v, u = v * step, u * step
    area = np.bincount(seg, minlength=n_seg).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        centres = (
            np.stack(
                [
                    np.bincount(seg, weights=u, minlength=n_seg),
                    np.bincount(seg, weights=v, minlength=n_seg),
                ],
                1,
            )
            / area[:, None]
        )
    z_ok = np.isfinite(depth) & (depth >= config.min_depth_m) & (depth <= config.max_depth_m)
    ok = z_ok[v, u]
    seg, v, u = seg[ok], v[ok], u[ok]
    counts = np.bincount(seg, minlength=n_seg) * step * step
    big = counts >= config.min_points
    take = big[seg]
    seg, v, u = seg[take], v[take], u[take]
    z = depth[v, u].astype(np.float64)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    points_c = np.stack([(u - cx) * (z / fx), (v - cy) * (z / fy), z], axis=1)
    points_w = points_c @ T_wc[:3, :3].T + T_wc[:3, 3]
    colours = np.asarray(rgb)[v, u].astype(np.float64) if rgb is not None else palette[seg]
    raw_counts = np.bincount(seg, minlength=n_seg).astype(np.float64)
    centroids = np.stack([np.bincount(seg, weights=points_w[:, a], minlength=n_seg) for a in range(3)], 1)
    centroids /= np.maximum(raw_counts, 1.0)[:, None]
    raw_counts *= step * step
    if not big.any() or not config.voxel_m:
        return big, centres, centroids, raw_counts, points_w, colours, seg
    keys = _voxel_keys(seg, points_w, float(config.voxel_m))
    uniq, inverse, vcount = np.unique(keys, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    vox_seg = np.zeros(len(uniq), dtype=np.int64)
    vox_seg[inverse] = seg
    sums = np.stack(
        [np.bincount(inverse, weights=c, minlength=len(uniq)) for c in (*points_w.T, *colours.T)], 1
    )
    # keys are segment-major, so the voxels come out grouped by segment
    return (
        big,
        centres,
        centroids,
        raw_counts,
        sums[:, :3] / vcount[:, None],
        sums[:, 3:] / vcount[:, None],
        vox_seg,
    )


# A segment's voxel box larger than this (cells) sends the frame to the numpy path, whose keys
# fall back to row codes: the kernels' linear cell key must fit in int64.
MAX_VOXEL_CELLS = 1 << 62


def _voxels_numba(masks, kept, step, depth, K, T_wc, rgb, palette, config):
    """`_voxels_numpy`'s outputs from the numba kernels (``extraction_kernels``); None when a
    segment's voxel box is too large for their cell keys."""
    masks = np.ascontiguousarray(masks)
    # float32 / float64 as given (the numpy path compares in the depth's own precision); others as float64
    depth = np.ascontiguousarray(
        depth, dtype=depth.dtype if depth.dtype in (np.float32, np.float64) else np.float64
    )
    zmin, zmax = depth.dtype.type(config.min_depth_m), depth.dtype.type(config.max_depth_m)
    kept = kept.astype(np.int64)
    area, usum, vsum, valid = extraction_kernels.sample_masks(masks, kept, step, depth, zmin, zmax)
    with np.errstate(invalid="ignore", divide="ignore"):
        centres = np.stack([usum / area, vsum / area], 1)
    big = valid * step * step >= config.min_points
    n_seg = len(kept)
    take = np.flatnonzero(big)
    colour = np.zeros((0, 0, 3), np.uint8) if rgb is None else np.ascontiguousarray(rgb, dtype=np.uint8)
    points, colours, vseg, raw, psum, ok = extraction_kernels.voxel_segments(
        masks, kept, take, valid[take], step, depth, zmin, zmax, K, T_wc, colour, np.ascontiguousarray(palette[take]),
        float(config.voxel_m or 0.0), float(MAX_VOXEL_CELLS),
    )  # fmt: skip
    if not ok:
        return None
    raw_counts = np.zeros(n_seg)
    raw_counts[take] = raw
    centroids = np.zeros((n_seg, 3))
    centroids[take] = psum / np.maximum(raw, 1.0)[:, None]
    return big, centres, centroids, raw_counts * step * step, points, colours, take[vseg]


def extract_segments(
    masks: np.ndarray,
    labels: np.ndarray,
    scores: np.ndarray | None,
    depth_m: np.ndarray,
    K: np.ndarray,
    T_wc: np.ndarray,
    rgb: np.ndarray | None = None,
    config: ExtractionConfig = ExtractionConfig(),
    class_names: Sequence[str] | None = None,
    timestamp_s: float = 0.0,
    frame_index: int = -1,
) -> list[Segment]:
    """Segments of one RGB-D frame.

    masks [K, H, W] bool (or [K, 1, H, W] / probabilities > 0.5), labels [K] 0-based class indices,
    scores [K] (None = all 1), depth_m [H, W] float metres (0 or NaN = no depth), K 3x3 intrinsics
    of the depth-registered image, T_wc 4x4 camera-to-world pose, rgb [H, W, 3] uint8 (optional;
    without it colours come from the label palette). Returns the kept segments in mask order.
    """
    masks, labels, scores, depth, K, T_wc, rgb = _check_inputs(masks, labels, scores, depth_m, K, T_wc, rgb)
    names = list(class_names) if class_names is not None else []
    if names and len(labels) and (labels.min() < 0 or labels.max() >= len(names)):
        raise InputError(
            f"labels range {labels.min()}..{labels.max()} but {len(names)} class names; "
            "fix: pass 0-based labels (torchvision's label - 1)"
        )
    drop = {c.lower() for c in config.drop_classes}
    name_of = np.array([n.lower() for n in names] + [""], dtype=object)
    keep = scores >= config.score_threshold
    if names and drop:
        keep &= ~np.isin(name_of[np.where(labels >= 0, labels, len(names))], list(drop))
    kept = np.flatnonzero(keep)
    if len(kept) == 0:
        return []
    step = int(config.pixel_stride)
    palette = LABEL_PALETTE[labels[kept] % len(LABEL_PALETTE)].astype(np.float64)
    colour_rgb = rgb if rgb is not None and config.colour_mode == "rgb" else None
    parts = None
    if extraction_kernels.HAVE_NUMBA:
        parts = _voxels_numba(masks, kept, step, depth, K, T_wc, colour_rgb, palette, config)
    if parts is None:
        parts = _voxels_numpy(masks[kept], step, depth, K, T_wc, colour_rgb, palette, config)
    big, centres, centroids, raw_counts, out_points, out_colours, out_seg = parts
    if not big.any():
        return []
    n_seg = len(kept)
    offsets = offsets_from_counts(np.bincount(out_seg, minlength=n_seg))
    out_colours = np.clip(np.rint(out_colours), 0, 255).astype(np.uint8)
    segments = []
    for j in np.flatnonzero(big):  # one small object per kept instance (not a pixel loop)
        a, b = offsets[j], offsets[j + 1]
        label = int(labels[kept[j]])
        segments.append(
            Segment(
                points_world=out_points[a:b],
                colours=out_colours[a:b],
                label=label,
                label_name=names[label] if names and 0 <= label < len(names) else str(label),
                score=float(scores[kept[j]]),
                centroid_world=centroids[j],
                centre_px=centres[j],
                n_raw_points=int(raw_counts[j]),
                instance=int(kept[j]),
                timestamp_s=float(timestamp_s),
                frame_index=int(frame_index),
            )
        )
    return segments


def segments_to_set(
    segments: Sequence[Segment],
    first_segment_id: int = 0,
    class_names: Sequence[str] | None = None,
) -> tuple[SegmentSet, np.ndarray]:
    """Segments -> (a `SegmentSet` in the segmappy layout, per-point colours [N, 3] uint8).

    Every segment is its own segment_id (first_segment_id, +1, ...) with duplicate_id 0 -- tracking
    instances across frames into one id with several duplicates is the map builder's job.
    """
    n = len(segments)
    ids = np.arange(first_segment_id, first_segment_id + n, dtype=np.int64)
    features = np.array(
        [[s.timestamp_s, s.score, *s.centre_px, s.frame_index, s.n_raw_points] for s in segments],
        dtype=np.float64,
    ).reshape(n, len(FEATURE_NAMES))
    seg = SegmentSet.from_list(
        [s.points_world for s in segments],
        segment_ids=ids,
        duplicate_ids=np.zeros(n, dtype=np.int64),
        label_ids=ids,
        labels=np.array([s.label for s in segments], dtype=np.int64),
        positions=np.array([s.centroid_world for s in segments], dtype=np.float64).reshape(n, 3),
        features=features,
        feature_names=list(FEATURE_NAMES),
        manifest=make_manifest(
            frame="world",
            class_names=list(class_names) if class_names is not None else None,
            generator={"name": "uavloc.segments.extraction"},
        ),
    )
    colours = np.concatenate([s.colours for s in segments]) if n else np.zeros((0, 3), dtype=np.uint8)
    return seg, colours


def write_segments(
    folder: str | os.PathLike,
    segments: Sequence[Segment],
    class_names: Sequence[str] | None = None,
    first_segment_id: int = 0,
    **manifest_extra: Any,
) -> Path:
    """Write ``segments`` (e.g. of a whole sequence) as a segmappy folder + ``colours_database.csv``."""
    seg, colours = segments_to_set(segments, first_segment_id, class_names)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_text_file(folder / COLOURS_FILE) as handle:
        sid = np.repeat(seg.segment_ids, seg.counts)
        np.savetxt(handle, np.column_stack([sid, np.zeros_like(sid), colours]).astype(np.int64), fmt="%d")
    manifest = dict(seg.manifest or {})
    manifest.update(manifest_extra)
    return write_segment_set(folder, seg, manifest=manifest)


def read_colours(folder: str | os.PathLike, seg: SegmentSet) -> np.ndarray:
    """Per-point colours [N, 3] uint8 of a folder written by `write_segments` (checked against ``seg``)."""
    path = Path(folder) / COLOURS_FILE
    if not path.is_file():
        raise MissingFileError(f"{path}: missing; fix: write the folder with write_segments(..., colours)")
    table = np.loadtxt(path, dtype=np.int64, ndmin=2)
    if table.shape != (len(seg.points), 5):
        raise InputError(
            f"{path}: {table.shape[0]} colour rows for {len(seg.points)} points; fix: rewrite the folder"
        )
    return table[:, 2:].astype(np.uint8)
