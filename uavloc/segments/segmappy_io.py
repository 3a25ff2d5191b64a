"""Reader and writer of the segmappy segment database layout, plus our small manifest.json.

Layout (space separated, no header; public segmappy/SegMatch folders load unchanged):

- ``segments_database.csv``   ``segment_id duplicate_id x y z`` per point (old form: ``segment_id x y z``);
  one (segment_id, duplicate_id) is one observation and its rows are contiguous.
- ``features_database.csv``   ``segment_id duplicate_id name1 value1 name2 value2 ...`` (optional)
- ``labels_database.csv``     ``segment_id label`` (optional)
- ``positions_database.csv``  ``segment_id duplicate_id x y z`` (optional)
- ``matches_database.csv``    rows of segment_ids that are the same object (optional)
- ``manifest.json``           ours (optional): format version, units "m", frame, class names, generator.

Files may carry one header line (segmappy's pandas reader expects one); it is detected and skipped.
Every write is atomic (temporary file in the same folder, then ``os.replace``); the manifest is
written last, so a folder with a manifest is complete.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from uavloc.errors import MissingFileError
from uavloc.io_atomic import atomic_text_file


def offsets_from_counts(counts: np.ndarray) -> np.ndarray:
    """Offsets [S+1] (int64) of segments whose point counts are ``counts`` [S]."""
    offsets = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets


def seg_index_from_offsets(offsets: np.ndarray) -> np.ndarray:
    """Per-point segment index [N] (int64) from offsets [S+1]."""
    counts = np.diff(offsets)
    return np.repeat(np.arange(len(counts), dtype=np.int64), counts)


def flatten_segments(segments: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """List of [n_i, 3] arrays -> (points [N, 3] float64, offsets [S+1] int64)."""
    counts = np.array([len(s) for s in segments], dtype=np.int64)
    if len(segments) == 0:
        return np.zeros((0, 3)), np.zeros(1, dtype=np.int64)
    points = np.concatenate([np.asarray(s, dtype=np.float64).reshape(-1, 3) for s in segments])
    return points, offsets_from_counts(counts)


@dataclass
class SegmentSet:
    """Segments, ids and the optional per-segment tables of a segmappy database.

    points [N, 3] float64 metres; offsets [S+1]: segment s is points[offsets[s]:offsets[s+1]];
    segment_ids, duplicate_ids [S] int64; label_ids/labels [L]: the label of each labelled
    segment_id; positions [S, 3] (NaN where absent) and features [S, F] (NaN where absent) are
    aligned with the segments; matches: rows of segment_ids that are the same object;
    point_extra [N, k]: any columns after x y z in the segments file; manifest: the parsed
    manifest.json or None.
    """

    points: np.ndarray
    offsets: np.ndarray
    segment_ids: np.ndarray
    duplicate_ids: np.ndarray
    label_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    positions: np.ndarray | None = None
    features: np.ndarray | None = None
    feature_names: list[str] = field(default_factory=list)
    matches: list[np.ndarray] = field(default_factory=list)
    point_extra: np.ndarray | None = None
    manifest: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        self.offsets = np.asarray(self.offsets, dtype=np.int64)
        self.segment_ids = np.asarray(self.segment_ids, dtype=np.int64)
        self.duplicate_ids = np.asarray(self.duplicate_ids, dtype=np.int64)
        self.label_ids = np.asarray(self.label_ids, dtype=np.int64)
        self.labels = np.asarray(self.labels, dtype=np.int64)
        s = len(self.segment_ids)
        if self.offsets.shape != (s + 1,) or self.offsets[0] != 0 or self.offsets[-1] != len(self.points):
            raise ValueError(f"offsets must have shape ({s + 1},), start at 0 and end at {len(self.points)}")
        if np.any(np.diff(self.offsets) < 0):
            raise ValueError("offsets must be non-decreasing")
        if self.duplicate_ids.shape != (s,):
            raise ValueError(f"duplicate_ids must have shape ({s},) like segment_ids")
        if self.label_ids.shape != self.labels.shape:
            raise ValueError("label_ids and labels must have the same length")
        if self.positions is not None:
            self.positions = np.asarray(self.positions, dtype=np.float64)
            if self.positions.shape != (s, 3):
                raise ValueError(
                    f"positions must be [{s}, 3], got {self.positions.shape}; fix: one row per segment"
                )
        if self.features is not None:
            self.features = np.asarray(self.features, dtype=np.float64)
            if self.features.shape != (s, len(self.feature_names)):
                raise ValueError(
                    f"features must be [{s}, {len(self.feature_names)}], got {self.features.shape}; "
                    "fix: one row per segment and one column per feature name"
                )
        if self.point_extra is not None:
            self.point_extra = np.asarray(self.point_extra, dtype=np.float64).reshape(len(self.points), -1)

    @classmethod
    def from_list(cls, segments: list[np.ndarray], segment_ids, duplicate_ids, **kwargs: Any) -> SegmentSet:
        """Build from a list of [n_i, 3] arrays (keyword arguments as in the dataclass)."""
        points, offsets = flatten_segments(segments)
        return cls(
            points=points, offsets=offsets, segment_ids=segment_ids, duplicate_ids=duplicate_ids, **kwargs
        )

    @property
    def n_segments(self) -> int:
        return len(self.segment_ids)

    @property
    def counts(self) -> np.ndarray:
        """Points per segment [S]."""
        return np.diff(self.offsets)

    def seg_index(self) -> np.ndarray:
        """Per-point segment index [N], the input of `uavloc.segments.preprocess`."""
        return seg_index_from_offsets(self.offsets)

    def segment(self, i: int) -> np.ndarray:
        """Points of segment i (a view, not a copy)."""
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def segments(self) -> list[np.ndarray]:
        """All segments as a list of views (convenience; the flat form is the fast one)."""
        return np.split(self.points, self.offsets[1:-1])

    def segment_labels(self, missing: int = -1) -> np.ndarray:
        """Label of every segment [S] through its segment_id (``missing`` where unlabelled)."""
        out = np.full(self.n_segments, missing, dtype=np.int64)
        if len(self.label_ids) == 0:
            return out
        order = np.argsort(self.label_ids, kind="stable")
        ids = self.label_ids[order]
        pos = np.clip(np.searchsorted(ids, self.segment_ids), 0, len(ids) - 1)
        hit = ids[pos] == self.segment_ids
        out[hit] = self.labels[order][pos[hit]]
        return out

    def select(self, index: np.ndarray) -> SegmentSet:
        """Subset (or reorder) of the segments by integer index or boolean mask, vectorised."""
        index = np.arange(self.n_segments)[np.asarray(index)]
        counts = self.counts[index]
        new_offsets = offsets_from_counts(counts)
        # point gather: for each kept segment, its start repeated + a running position inside it
        starts = np.repeat(self.offsets[:-1][index], counts)
        within = np.arange(new_offsets[-1]) - np.repeat(new_offsets[:-1], counts)
        take = starts + within
        kept_ids = np.unique(self.segment_ids[index])
        lab = np.isin(self.label_ids, kept_ids)
        return SegmentSet(
            points=self.points[take],
            offsets=new_offsets,
            segment_ids=self.segment_ids[index],
            duplicate_ids=self.duplicate_ids[index],
            label_ids=self.label_ids[lab],
            labels=self.labels[lab],
            positions=None if self.positions is None else self.positions[index],
            features=None if self.features is None else self.features[index],
            feature_names=list(self.feature_names),
            matches=[r for r in (m[np.isin(m, kept_ids)] for m in self.matches) if len(r) > 1],
            point_extra=None if self.point_extra is None else self.point_extra[take],
            manifest=None if self.manifest is None else dict(self.manifest),
        )


# --------------------------------------------------------------------------- names and manifest

SEGMENTS_FILE = "segments_database.csv"
FEATURES_FILE = "features_database.csv"
LABELS_FILE = "labels_database.csv"
POSITIONS_FILE = "positions_database.csv"
MATCHES_FILE = "matches_database.csv"
MANIFEST_FILE = "manifest.json"

MANIFEST_FORMAT = "segmappy"
MANIFEST_VERSION = 1
SUPPORTED_MANIFEST_VERSIONS = (1,)


def make_manifest(
    *,
    frame: str = "world_enu",
    class_names: list[str] | None = None,
    generator: dict[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """A manifest dict with the required keys; counts and feature names are filled in on write."""
    manifest: dict[str, Any] = {
        "format": MANIFEST_FORMAT,
        "format_version": MANIFEST_VERSION,
        "units": "m",
        "frame": frame,
    }
    if class_names is not None:
        manifest["class_names"] = list(class_names)
    if generator is not None:
        manifest["generator"] = dict(generator)
    manifest.update(extra)
    return manifest


def read_manifest(folder: str | os.PathLike) -> dict[str, Any] | None:
    """Parse ``folder/manifest.json`` and check its keys, or None when there is none."""
    path = Path(folder) / MANIFEST_FILE
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc}); fix: rewrite it or delete it") from None
    validate_manifest(manifest, path)
    return manifest


def validate_manifest(manifest: Any, path: str | os.PathLike = MANIFEST_FILE) -> None:
    """Refuse a manifest of another format, version or unit with a one-line ValueError."""
    if not isinstance(manifest, dict):
        raise ValueError(
            f"{path}: must hold a JSON object; fix: write {{'format_version': 1, 'units': 'm', ...}}"
        )
    fmt = manifest.get("format", MANIFEST_FORMAT)
    if fmt != MANIFEST_FORMAT:
        raise ValueError(
            f"{path}: format is {fmt!r}, not {MANIFEST_FORMAT!r}; fix: point at a segmappy folder"
        )
    version = manifest.get("format_version")
    if version not in SUPPORTED_MANIFEST_VERSIONS:
        raise ValueError(
            f"{path}: format_version {version!r} is not supported (supported: {SUPPORTED_MANIFEST_VERSIONS}); "
            "fix: regenerate the data or upgrade uavloc"
        )
    units = manifest.get("units")
    if units != "m":
        raise ValueError(f"{path}: units is {units!r}; fix: store points in metres and set units to 'm'")
    names = manifest.get("class_names")
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise ValueError(f"{path}: class_names must be a list of strings; fix: e.g. ['box', 'pole']")
    if "frame" in manifest and not isinstance(manifest["frame"], str):
        raise ValueError(f"{path}: frame must be a string such as 'world_enu'; fix: set it")


def _check_against_manifest(seg: SegmentSet, manifest: dict[str, Any], path: Path) -> None:
    counts = manifest.get("counts", {})
    actual = {"segments": seg.n_segments, "points": len(seg.points)}
    for key, value in actual.items():
        if key in counts and counts[key] != value:
            raise ValueError(
                f"{path}: counts.{key} is {counts[key]} but the files hold {value}; "
                "fix: the folder is incomplete or was edited, regenerate it"
            )
    names = manifest.get("class_names")
    if names is not None and len(seg.labels) and (seg.labels.min() < 0 or seg.labels.max() >= len(names)):
        raise ValueError(
            f"{path}: labels range {seg.labels.min()}..{seg.labels.max()} but {len(names)} class_names; "
            "fix: list one class name per label value"
        )


# --------------------------------------------------------------------------- low-level parsing


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _first_tokens(path: Path) -> list[str]:
    """Tokens of the first non-empty, non-comment line (empty list for an empty file)."""
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            tokens = line.split()
            if tokens and not tokens[0].startswith("#"):
                return tokens
    return []


def _load_table(path: Path, row_hint: str) -> np.ndarray:
    """Whitespace-separated numeric table [R, C] float64; one optional header line is skipped."""
    tokens = _first_tokens(path)
    if not tokens:
        return np.zeros((0, 0))
    skip = 0 if all(_is_number(t) for t in tokens) else 1
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data" for header-only files
            table = np.loadtxt(path, dtype=np.float64, ndmin=2, skiprows=skip, comments="#")
    except ValueError as exc:
        reason = str(exc).split(";")[0].strip().rstrip(".")
        raise ValueError(f"{path}: malformed row ({reason}); fix: every row must be '{row_hint}'") from None
    return table


def _int_column(values: np.ndarray, path: Path, name: str) -> np.ndarray:
    ints = np.rint(values).astype(np.int64)
    bad = np.flatnonzero(ints != values)
    if len(bad):
        raise ValueError(
            f"{path}: {name} {values[bad[0]]!r} on data row {bad[0] + 1} is not an integer; fix: write integer ids"
        )
    return ints


def _pair_codes(*pairs: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
    """Consistent integer codes for (segment_id, duplicate_id) pairs across several arrays."""
    stacked = np.concatenate([np.stack([s, d], axis=1) for s, d in pairs]) if pairs else np.zeros((0, 2))
    if len(stacked) == 0:
        return [np.zeros(0, dtype=np.int64) for _ in pairs]
    _, inverse = np.unique(stacked, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    splits = np.cumsum([len(s) for s, _ in pairs])[:-1]
    return np.split(inverse, splits)


def _read_segments(path: Path):
    table = _load_table(path, "segment_id duplicate_id x y z")
    if table.size == 0:
        return (
            np.zeros((0, 3)),
            np.zeros(1, dtype=np.int64),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            None,
        )
    n_cols = table.shape[1]
    if n_cols < 4:
        raise ValueError(
            f"{path}: rows have {n_cols} columns; fix: every row must be 'segment_id duplicate_id x y z'"
        )
    sid = _int_column(table[:, 0], path, "segment_id")
    if n_cols == 4:  # old segmappy form without duplicate ids
        did = np.zeros_like(sid)
        xyz, extra = table[:, 1:4], None
    else:
        did = _int_column(table[:, 1], path, "duplicate_id")
        xyz, extra = table[:, 2:5], (table[:, 5:] if n_cols > 5 else None)
    change = np.ones(len(sid), dtype=bool)
    change[1:] = (sid[1:] != sid[:-1]) | (did[1:] != did[:-1])
    starts = np.flatnonzero(change)
    offsets = np.append(starts, len(sid)).astype(np.int64)
    b_sid, b_did = sid[starts], did[starts]
    (codes,) = _pair_codes((b_sid, b_did))
    if len(np.unique(codes)) != len(codes):
        order = np.argsort(codes, kind="stable")
        dup = np.flatnonzero(codes[order][1:] == codes[order][:-1])[0]
        first, second = order[dup], order[dup + 1]
        raise ValueError(
            f"{path}: id collision: (segment_id {b_sid[first]}, duplicate_id {b_did[first]}) appears in two "
            f"separate blocks (data rows {starts[first] + 1} and {starts[second] + 1}); "
            "fix: keep each observation's rows contiguous or give the second one a new duplicate_id"
        )
    return np.ascontiguousarray(xyz), offsets, b_sid, b_did, extra


def _align_rows(
    path: Path, seg_sid: np.ndarray, seg_did: np.ndarray, row_sid: np.ndarray, row_did: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For rows keyed by (sid, did): (segment index of each matching row, row index)."""
    seg_codes, row_codes = _pair_codes((seg_sid, seg_did), (row_sid, row_did))
    if len(np.unique(row_codes)) != len(row_codes):
        raise ValueError(
            f"{path}: the same (segment_id, duplicate_id) appears on two rows; fix: keep one row each"
        )
    lookup = np.full(int(max(seg_codes.max(initial=-1), row_codes.max(initial=-1))) + 1, -1, dtype=np.int64)
    lookup[seg_codes] = np.arange(len(seg_codes))
    seg_of_row = lookup[row_codes]
    hit = seg_of_row >= 0
    return seg_of_row[hit], np.flatnonzero(hit)


def _read_positions(path: Path, seg_sid: np.ndarray, seg_did: np.ndarray) -> np.ndarray:
    table = _load_table(path, "segment_id duplicate_id x y z")
    positions = np.full((len(seg_sid), 3), np.nan)
    if table.size == 0:
        return positions
    if table.shape[1] == 4:
        sid, did, xyz = table[:, 0], np.zeros(len(table)), table[:, 1:4]
    elif table.shape[1] == 5:
        sid, did, xyz = table[:, 0], table[:, 1], table[:, 2:5]
    else:
        raise ValueError(
            f"{path}: rows have {table.shape[1]} columns; fix: rows must be 'segment_id duplicate_id x y z'"
        )
    sid, did = _int_column(sid, path, "segment_id"), _int_column(did, path, "duplicate_id")
    seg, row = _align_rows(path, seg_sid, seg_did, sid, did)
    positions[seg] = xyz[row]
    return positions


def _read_labels(path: Path) -> tuple[np.ndarray, np.ndarray]:
    table = _load_table(path, "segment_id label")
    if table.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if table.shape[1] != 2:
        raise ValueError(f"{path}: rows have {table.shape[1]} columns; fix: rows must be 'segment_id label'")
    ids = _int_column(table[:, 0], path, "segment_id")
    labels = _int_column(table[:, 1], path, "label")
    uniq, first = np.unique(ids, return_index=True)
    if len(uniq) != len(ids):
        # repeated rows are fine when they agree
        order = np.argsort(ids, kind="stable")
        same_id = ids[order][1:] == ids[order][:-1]
        clash = same_id & (labels[order][1:] != labels[order][:-1])
        if clash.any():
            bad = ids[order][1:][clash][0]
            raise ValueError(f"{path}: segment_id {bad} has two different labels; fix: keep one label per id")
        ids, labels = ids[first], labels[first]
    return ids, labels


def _read_features(
    path: Path, seg_sid: np.ndarray, seg_did: np.ndarray
) -> tuple[np.ndarray | None, list[str]]:
    lines = [line.split() for line in path.read_text(encoding="utf-8").splitlines()]
    lines = [t for t in lines if t and not t[0].startswith("#")]
    if not lines:
        return None, []
    lengths = {len(t) for t in lines}
    if len(lengths) != 1:
        bad = next(i for i, t in enumerate(lines) if len(t) != len(lines[0]))
        raise ValueError(
            f"{path}: row {bad + 1} has {len(lines[bad])} fields but row 1 has {len(lines[0])}; "
            "fix: every row must be 'segment_id duplicate_id name1 value1 ...' with the same features"
        )
    table = np.array(lines, dtype=str)
    with_did = table.shape[1] >= 2 and _is_number(table[0, 1])
    first = 2 if with_did else 1
    if (table.shape[1] - first) % 2 != 0:
        raise ValueError(
            f"{path}: names and values do not pair up; fix: rows must be 'id dup name value name value ...'"
        )
    names_table = table[:, first::2]
    names = names_table[0].tolist()
    differs = np.flatnonzero(np.any(names_table != names_table[0], axis=1))
    if len(differs):
        raise ValueError(
            f"{path}: row {differs[0] + 1} names its features differently from row 1; fix: same names in the same order"
        )
    try:
        sid = table[:, 0].astype(np.float64)
        did = table[:, 1].astype(np.float64) if with_did else np.zeros(len(table))
        values = table[:, first + 1 :: 2].astype(np.float64)
    except ValueError as exc:
        raise ValueError(
            f"{path}: malformed value ({exc}); fix: ids and feature values must be numbers"
        ) from None
    sid, did = _int_column(sid, path, "segment_id"), _int_column(did, path, "duplicate_id")
    features = np.full((len(seg_sid), len(names)), np.nan)
    seg, row = _align_rows(path, seg_sid, seg_did, sid, did)
    features[seg] = values[row]
    return features, names


def _read_matches(path: Path) -> list[np.ndarray]:
    rows = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        try:
            rows.append(np.array([int(float(t)) for t in tokens], dtype=np.int64))
        except ValueError:
            raise ValueError(
                f"{path}: row {number} is not a list of segment ids; fix: space-separated integers"
            ) from None
    return rows


# --------------------------------------------------------------------------- public read / write


def read_segment_set(folder: str | os.PathLike, *, check_manifest: bool = True) -> SegmentSet:
    """Load a segmappy folder (ours or public) into a `SegmentSet`.

    Only ``segments_database.csv`` is required; labels, positions, features, matches and the
    manifest are read when present. Positions/features rows are aligned to the segments by
    (segment_id, duplicate_id); segments without a row get NaN, rows without a segment are ignored.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise MissingFileError(
            f"{folder}: segment folder not found; fix: pass the folder holding {SEGMENTS_FILE}"
        )
    seg_path = folder / SEGMENTS_FILE
    if not seg_path.is_file():
        raise MissingFileError(f"{seg_path}: missing; fix: a segmappy folder needs {SEGMENTS_FILE}")
    manifest = read_manifest(folder) if check_manifest else None
    points, offsets, sid, did, extra = _read_segments(seg_path)
    label_ids = labels = np.zeros(0, dtype=np.int64)
    if (folder / LABELS_FILE).is_file():
        label_ids, labels = _read_labels(folder / LABELS_FILE)
    positions = None
    if (folder / POSITIONS_FILE).is_file():
        positions = _read_positions(folder / POSITIONS_FILE, sid, did)
    features, names = None, []
    if (folder / FEATURES_FILE).is_file():
        features, names = _read_features(folder / FEATURES_FILE, sid, did)
    matches = _read_matches(folder / MATCHES_FILE) if (folder / MATCHES_FILE).is_file() else []
    seg = SegmentSet(
        points=points,
        offsets=offsets,
        segment_ids=sid,
        duplicate_ids=did,
        label_ids=label_ids,
        labels=labels,
        positions=positions,
        features=features,
        feature_names=names,
        matches=matches,
        point_extra=extra,
        manifest=manifest,
    )
    if manifest is not None:
        _check_against_manifest(seg, manifest, folder / MANIFEST_FILE)
    return seg


_CHUNK_ROWS = 200_000


def _write_rows(handle: IO[str], row_fmt: str, int_cols: list[np.ndarray], float_cols: np.ndarray) -> None:
    """Format rows chunk by chunk with one %-operation per chunk (about 1 us per row)."""
    n = len(float_cols) if float_cols.ndim == 2 else len(int_cols[0])
    for start in range(0, n, _CHUNK_ROWS):
        stop = min(n, start + _CHUNK_ROWS)
        cols = [c[start:stop].tolist() for c in int_cols] + [c.tolist() for c in float_cols[start:stop].T]
        flat = [v for row in zip(*cols) for v in row]
        handle.write((row_fmt * (stop - start)) % tuple(flat))


def write_segment_set(
    folder: str | os.PathLike,
    seg: SegmentSet,
    *,
    manifest: dict[str, Any] | None = None,
    float_fmt: str = "%.6f",
) -> Path:
    """Write ``seg`` in the segmappy layout (atomic per file) and the manifest last.

    ``manifest`` (else ``seg.manifest``) is validated, completed with counts and feature names,
    and written when given. Points are written with ``float_fmt`` (default: micrometres).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = manifest if manifest is not None else seg.manifest
    if manifest is not None:
        validate_manifest(manifest, folder / MANIFEST_FILE)
    counts = seg.counts
    with atomic_text_file(folder / SEGMENTS_FILE) as handle:
        sid = np.repeat(seg.segment_ids, counts)
        did = np.repeat(seg.duplicate_ids, counts)
        _write_rows(handle, f"%d %d {float_fmt} {float_fmt} {float_fmt}\n", [sid, did], seg.points)
    if len(seg.label_ids):
        with atomic_text_file(folder / LABELS_FILE) as handle:
            _write_rows(handle, "%d %d\n", [seg.label_ids, seg.labels], np.zeros((len(seg.labels), 0)))
    if seg.positions is not None:
        ok = np.all(np.isfinite(seg.positions), axis=1)
        with atomic_text_file(folder / POSITIONS_FILE) as handle:
            fmt = f"%d %d {float_fmt} {float_fmt} {float_fmt}\n"
            _write_rows(handle, fmt, [seg.segment_ids[ok], seg.duplicate_ids[ok]], seg.positions[ok])
    if seg.features is not None and seg.feature_names:
        for name in seg.feature_names:
            if not name or any(c.isspace() for c in name) or _is_number(name):
                raise ValueError(
                    f"feature name {name!r} would not read back; fix: use non-numeric names without spaces"
                )
        ok = np.all(np.isfinite(seg.features), axis=1)
        body = " ".join(f"{name.replace('%', '%%')} %.9g" for name in seg.feature_names)
        with atomic_text_file(folder / FEATURES_FILE) as handle:
            fmt = f"%d %d {body}\n"
            _write_rows(handle, fmt, [seg.segment_ids[ok], seg.duplicate_ids[ok]], seg.features[ok])
    if seg.matches:
        with atomic_text_file(folder / MATCHES_FILE) as handle:
            handle.write("".join(" ".join(str(int(v)) for v in row) + "\n" for row in seg.matches))
    if manifest is not None:
        manifest = dict(manifest)
        manifest["counts"] = {
            "segments": seg.n_segments,
            "points": int(len(seg.points)),
            "segment_ids": int(len(np.unique(seg.segment_ids))),
        }
        if seg.feature_names:
            manifest["feature_names"] = list(seg.feature_names)
        write_manifest(folder, manifest)
    return folder


def write_manifest(folder: str | os.PathLike, manifest: dict[str, Any]) -> Path:
    """Validate and write ``folder/manifest.json`` atomically."""
    path = Path(folder) / MANIFEST_FILE
    validate_manifest(manifest, path)
    with atomic_text_file(path) as handle:
        handle.write(json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return path
