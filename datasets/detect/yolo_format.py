"""YOLO-format detection sets: ``images/**``, ``labels/**.txt`` (``cls cx cy w h`` normalised), ``data.yaml``.

``data.yaml`` holds ``names`` and optionally ``train``/``val``/``test`` as folders or text files of
image paths relative to ``path`` (the layout Ultralytics reads unchanged); without them the
DataModule splits by group (the first folder below ``images/``, e.g. one clip).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from datasets.detect.records import DetRecord, DetSet, image_size
from uavloc.errors import DataError
from uavloc.io_atomic import write_text_atomic

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
MANIFEST = "data.yaml"


def label_path(image: Path, root: Path) -> Path:
    """``<root>/images/<rel>.ext`` -> ``<root>/labels/<rel>.txt``."""
    rel = image.relative_to(root / "images")
    return root / "labels" / rel.with_suffix(".txt")


def parse_label_file(path: Path, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes xyxy in pixels and classes of one YOLO label file (missing file = no objects)."""
    if not path.is_file():
        return np.zeros((0, 4), np.float32), np.zeros(0, np.int64)
    text = path.read_text().strip()
    if not text:
        return np.zeros((0, 4), np.float32), np.zeros(0, np.int64)
    try:
        rows = np.asarray([line.split()[:5] for line in text.splitlines() if line.strip()], dtype=np.float64)
    except ValueError:
        raise DataError(f"{path}: YOLO label lines must be 'cls cx cy w h' numbers") from None
    if rows.ndim != 2 or rows.shape[1] != 5:
        raise DataError(f"{path}: YOLO label lines must have 5 columns 'cls cx cy w h'")
    cx, cy, w, h = rows[:, 1] * width, rows[:, 2] * height, rows[:, 3] * width, rows[:, 4] * height
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
    return boxes.astype(np.float32), rows[:, 0].astype(np.int64)


def format_label_lines(boxes: np.ndarray, classes: np.ndarray, width: int, height: int) -> str:
    """YOLO label text of xyxy pixel boxes."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    cx = (b[:, 0] + b[:, 2]) / 2 / width
    cy = (b[:, 1] + b[:, 3]) / 2 / height
    w = (b[:, 2] - b[:, 0]) / width
    h = (b[:, 3] - b[:, 1]) / height
    return "".join(
        f"{int(c)} {x:.6f} {y:.6f} {ww:.6f} {hh:.6f}\n" for c, x, y, ww, hh in zip(classes, cx, cy, w, h)
    )


def write_manifest(
    root: Path,
    names: Sequence[str],
    splits: dict[str, Sequence[str]] | None = None,
    extra: dict | None = None,
) -> Path:
    """``data.yaml`` with ``names`` and per-split list files ``<split>.txt`` of image paths (relative to root)."""
    root = Path(root)
    data: dict = {"path": str(root.resolve()), "names": {i: n for i, n in enumerate(names)}, "nc": len(names)}
    for split, images in (splits or {}).items():
        write_text_atomic(root / f"{split}.txt", "".join(f"./{p}\n" for p in images))
        data[split] = f"{split}.txt"
    data.update(extra or {})
    write_text_atomic(root / MANIFEST, yaml.safe_dump(data, sort_keys=False))
    return root / MANIFEST


def _names(data: dict, source: Path) -> list[str]:
    names = data.get("names")
    if isinstance(names, dict):
        return [str(names[k]) for k in sorted(names, key=int)]
    if isinstance(names, list):
        return [str(n) for n in names]
    raise DataError(f"{source}: 'names' must be a list or an index->name mapping")


def _split_images(root: Path, entry: str | list) -> list[Path]:
    entries = entry if isinstance(entry, list) else [entry]
    images: list[Path] = []
    for e in entries:
        p = (root / e).resolve() if not Path(e).is_absolute() else Path(e)
        if p.is_dir():
            images += sorted(q for q in p.rglob("*") if q.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            images += [(root / line.strip()).resolve() for line in p.read_text().splitlines() if line.strip()]
        else:
            raise DataError(
                f"{root / MANIFEST}: split entry {e!r} is neither a folder nor a list file under {root}"
            )
    return images


def read_yolo(root: str | Path) -> DetSet:
    """Read a YOLO set; groups are the first folder below ``images/`` (or the file stem's clip prefix)."""
    root = Path(root)
    manifest = root / MANIFEST
    if not manifest.is_file():
        raise DataError(
            f"{root}: no {MANIFEST}; point data.root at a YOLO folder (images/, labels/, data.yaml) or convert "
            "one with `python -m datasets.detect halmstad --out DIR`"
        )
    try:
        data = yaml.safe_load(manifest.read_text()) or {}
    except yaml.YAMLError as exc:
        raise DataError(f"{manifest}: not valid YAML ({exc})") from None
    names = _names(data, manifest)
    splits_given = [s for s in ("train", "val", "test") if data.get(s)]
    images_root = root / "images"
    if splits_given:
        per_split = {s: _split_images(root, data[s]) for s in splits_given}
        images = sorted({p for v in per_split.values() for p in v})
    else:
        if not images_root.is_dir():
            raise DataError(f"{root}: no images/ folder")
        images = sorted(p.resolve() for p in images_root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
        per_split = {}
    if not images:
        raise DataError(f"{root}: no images found (looked for {', '.join(IMAGE_SUFFIXES)} under images/)")
    records = []
    index = {}
    resolved_root = root.resolve()
    for i, path in enumerate(images):
        sizes = data.get("image_sizes", {})
        rel = path.relative_to(resolved_root / "images")
        w, h = sizes.get(str(rel.parent), None) or image_size(path)
        boxes, classes = parse_label_file(label_path(path, resolved_root), w, h)
        group = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        records.append(DetRecord(path, w, h, boxes, classes, group, image_id=i + 1))
        index[path] = i
    splits = {s: np.asarray([index[p] for p in v], dtype=np.int64) for s, v in per_split.items()}
    out = DetSet(records, names, splits, root)
    out.check_classes()
    return out


def write_yolo_labels(root: Path, record: DetRecord) -> None:
    """The label file of one record (empty for an image without objects)."""
    write_text_atomic(
        label_path(record.image, root),
        format_label_lines(record.boxes, record.classes, record.width, record.height),
    )
