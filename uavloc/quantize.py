"""Post-training int8 quantisation of exported models for CPU inference (onnxruntime).

- ``quantize_model``, PiLoT extractors: static QDQ quantisation (per-channel int8 weights, uint8
  activations calibrated on the user's own frames) runs the extractor 2-2.4x faster on a CPU with
  AVX-512 VNNI (benchmarks/extractor_speed.py) at a feature cosine of about 0.99 to the float model.
- ``quantize_dynamic_model``, Mask R-CNN-lite: per-channel int8 weights of the MatMul/Gemm layers
  (the box head), activations quantized per call from their own range, so no calibration frames.
  Convolutions stay float: static int8 convs in the Mask R-CNN-lite graph moved nearly every box
  (docs/maskrcnn_lite.md, "int8"). Only for graphs of batch 1: the activation range is taken over
  the whole batch, so in a batched model (SegMap, LandNet) one sample's output would depend on the
  others in its batch, and map and query descriptors would stop being comparable.

onnxruntime's quantiser does the graph work; this module picks calibration frames, keeps the
uavloc metadata, records what was done, checks the result and writes atomically.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from uavloc.errors import DataError, InputError, ModelFileError
from uavloc.localization.extractor import network_input
from uavloc.model import read_metadata, update_preprocessing

QUANTIZABLE_FAMILIES = ("pilot",)
DYNAMIC_FAMILIES = ("maskrcnn",)  # batch 1 graphs: see the module docstring
DYNAMIC_OPS = ("MatMul", "Gemm")
_DYNAMIC_INT8_OPS = ("MatMulInteger", "DynamicQuantizeMatMul")
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def calibration_images(
    sources: Sequence[str | os.PathLike], width: int, multiple: int = 8, count: int = 32
) -> list[np.ndarray]:
    """Up to ``count`` RGB frames, spread evenly over the image files of ``sources``, at the working size.

    A source is a sequence folder (``images/``), a folder of sequences, an image folder or one image
    file; frames are resized
    to ``width`` (height by the aspect ratio), both rounded down to ``multiple``.
    """
    import cv2

    files: list[Path] = []
    for src in sources:
        path = Path(src)
        if path.is_file():
            files.append(path)
        elif path.is_dir():  # a sequence, a folder of sequences (their images/ only, never depth/), or images
            folders = [path / "images"] if (path / "images").is_dir() else sorted(path.rglob("images"))
            for folder in [f for f in folders if f.is_dir()] or [path]:
                files.extend(sorted(p for p in folder.rglob("*") if p.suffix.lower() in _IMAGE_SUFFIXES))
        else:
            raise DataError(f"{path}: no such calibration image, image folder or sequence folder")
    if not files:
        raise DataError(
            f"no images under {[str(s) for s in sources]}; pass frames like the ones you will fly"
        )
    picks = [files[int(i)] for i in np.unique(np.linspace(0, len(files) - 1, min(count, len(files))).round())]
    images = []
    for path in picks:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"{path}: not a readable image; remove it from the calibration set")
        h, w = bgr.shape[:2]
        W = max(multiple, int(width) // multiple * multiple)
        H = max(multiple, int(round(h * W / w)) // multiple * multiple)
        images.append(np.ascontiguousarray(cv2.resize(bgr, (W, H), interpolation=cv2.INTER_AREA)[..., ::-1]))
    return images


def _batches(images: Iterable[np.ndarray]) -> list[dict[str, np.ndarray]]:
    return [{"image": network_input([im])} for im in images]


def feature_agreement(float_model: str | os.PathLike, quant_model: str | os.PathLike,
                      images: Sequence[np.ndarray]) -> dict[str, float]:  # fmt: skip
    """Mean per-pixel cosine of each features output, and mean |difference| of each confidence output."""
    import onnxruntime as ort

    a = ort.InferenceSession(str(float_model), providers=["CPUExecutionProvider"])
    b = ort.InferenceSession(str(quant_model), providers=["CPUExecutionProvider"])
    names = [o.name for o in a.get_outputs()]
    scores: dict[str, list[float]] = {n: [] for n in names}
    for feed in _batches(images):
        for name, u, v in zip(names, a.run(names, feed), b.run(names, feed)):
            if name.startswith("features"):
                scores[name].append(float(np.mean(np.sum(u * v, axis=1))))
            else:
                scores[name].append(float(np.mean(np.abs(u - v))))
    return {n: float(np.mean(s)) for n, s in scores.items()}


def quantize_model(
    model: str | os.PathLike,
    out: str | os.PathLike,
    images: Sequence[np.ndarray],
    min_cosine: float = 0.95,
) -> dict[str, float]:
    """Write an int8 copy of ``model`` to ``out`` calibrated on ``images``; returns the agreement scores.

    Refuses (and writes nothing) when any features output drifts below ``min_cosine`` from the float
    model: a calibration set unlike the flight, or a model that does not survive int8.
    """
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    model, out = Path(model), Path(out)
    meta = read_metadata(model)
    if meta.family not in QUANTIZABLE_FAMILIES:
        raise ModelFileError(
            f"{model}: a '{meta.family}' model; int8 quantisation is supported for {list(QUANTIZABLE_FAMILIES)}"
        )
    if meta.preprocessing.get("quantization"):
        raise InputError(
            f"{model}: already quantised ({meta.preprocessing['quantization']}); pass the float model"
        )
    if not images:
        raise DataError(
            "quantisation needs calibration images; pass --calibration <sequence or image folder>"
        )

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(_batches(images))

        def get_next(self):  # onnxruntime's protocol: the next feed, None when done
            return next(self._it, None)

    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".quantize-") as tmp:
        raw = Path(tmp) / "int8.onnx"
        quantize_static(
            str(model),
            str(raw),
            Reader(),
            quant_format=QuantFormat.QDQ,
            per_channel=True,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
        )
        scores = feature_agreement(model, raw, images)
        worst = min(v for k, v in scores.items() if k.startswith("features"))
        if worst < min_cosine:
            raise ModelFileError(
                f"{model}: int8 features agree with the float model only to cosine {worst:.3f} < {min_cosine}; "
                "calibrate on frames like the flight, or fly the float model"
            )
        _record(raw, {"scheme": "int8 QDQ, per-channel weights", "calibration_images": len(images),
                      "agreement": {k: round(v, 4) for k, v in scores.items()}})  # fmt: skip
        os.replace(raw, out)
    return scores


def quantize_dynamic_model(model: str | os.PathLike, out: str | os.PathLike) -> dict:
    """Write a copy of ``model`` with int8 MatMul/Gemm weights to ``out``; returns what was recorded
    in its ``preprocessing.quantization``. Refuses (writing nothing) a quantised model, a family
    outside ``DYNAMIC_FAMILIES`` and a graph without MatMul/Gemm, where it would change nothing."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model, out = Path(model), Path(out)
    meta = read_metadata(model)
    if meta.preprocessing.get("quantization"):
        raise InputError(
            f"{model}: already quantised ({meta.preprocessing['quantization']}); pass the float model"
        )
    if meta.family not in DYNAMIC_FAMILIES:
        hint = "use the calibrated static quantisation (no --dynamic)" if meta.family in QUANTIZABLE_FAMILIES \
            else "fly the float model"  # fmt: skip
        raise ModelFileError(
            f"{model}: a '{meta.family}' model; dynamic int8 is for {list(DYNAMIC_FAMILIES)} (batch-1 graphs: "
            f"in a batch, one sample's output would depend on the others'); {hint}"
        )
    proto = onnx.load(str(model))
    candidates = _count_ops(proto.graph, DYNAMIC_OPS)
    if candidates == 0:
        raise ModelFileError(
            f"{model}: a '{meta.family}' graph without MatMul/Gemm layers; dynamic int8 would change "
            "nothing; fly the float model"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".quantize-") as tmp:
        raw = Path(tmp) / "int8.onnx"
        quantize_dynamic(
            proto,
            raw,
            op_types_to_quantize=list(DYNAMIC_OPS),
            per_channel=True,
            # 7-bit weights: on x86 CPUs without VNNI (AVX2, AVX-512 w/o VNNI) onnxruntime's uint8 x
            # int8 kernel adds pairs of products in int16 (VPMADDUBSW), which saturates with 8-bit
            # weights. It did, on an AMD EPYC with AVX2 only: the box head drifted 12% of its range
            # and detections changed (tests/uavloc/test_quantize.py). 7 bits cannot saturate there.
            reduce_range=True,
            weight_type=QuantType.QInt8,
            extra_options={"EnableSubgraph": True},
        )
        done = _count_ops(onnx.load(str(raw)).graph, _DYNAMIC_INT8_OPS)
        info = {"scheme": "int8 dynamic, per-channel 7-bit MatMul/Gemm weights", "quantized_nodes": done,
                "float_nodes": candidates - done}  # fmt: skip
        _record(raw, info)
        os.replace(raw, out)
    return info


def _count_ops(graph, op_types: Sequence[str]) -> int:
    """Nodes of ``op_types`` in ``graph`` and its subgraphs (If / Loop branches)."""
    import onnx

    n = 0
    for node in graph.node:
        n += node.op_type in op_types
        for attr in node.attribute:
            if attr.type == onnx.AttributeProto.GRAPH:
                n += _count_ops(attr.g, op_types)
    return n


def _record(path: Path, info: dict) -> None:
    """Add ``preprocessing.quantization`` to the file's uavloc metadata (the rest is kept as exported)."""
    import onnx

    proto = onnx.load(str(path))
    update_preprocessing(proto, {"quantization": info}, f"{path} (the quantiser's output)")
    onnx.save(proto, str(path))
