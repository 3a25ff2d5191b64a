"""int8 quantisation of a PiLoT extractor: calibrated on real aerial imagery, checked against the float model."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from uavloc.errors import DataError, InputError, ModelFileError
from uavloc.model import read_metadata
from uavloc.quantize import calibration_images, feature_agreement, quantize_model


@pytest.fixture(scope="module")
def aerial_folder(tmp_path_factory, shared_data) -> Path:
    """Crops of the real Brighton orthophoto, as a folder of frames."""
    ortho = cv2.imread(str(shared_data / "nodeodm_brighton" / "odm_orthophoto.tif"), cv2.IMREAD_COLOR)
    folder = tmp_path_factory.mktemp("frames")
    rng = np.random.default_rng(0)
    for i in range(10):
        y, x = rng.integers(0, ortho.shape[0] - 96), rng.integers(0, ortho.shape[1] - 128)
        cv2.imwrite(str(folder / f"{i:03d}.png"), ortho[y : y + 96, x : x + 128])
    return folder


def test_calibration_frames_are_spread_and_sized(aerial_folder, tmp_path):
    (tmp_path / "seq" / "images").mkdir(parents=True)
    (tmp_path / "seq" / "depth").mkdir()
    for i in range(4):
        cv2.imwrite(str(tmp_path / "seq" / "images" / f"{i}.png"), np.full((30, 40, 3), 50 * i, np.uint8))
        cv2.imwrite(str(tmp_path / "seq" / "depth" / f"{i}.png"), np.full((30, 40), 255, np.uint8))
    images = calibration_images([tmp_path], width=64, count=3)  # a folder of sequences: images/ only
    assert [im.shape for im in images] == [(48, 64, 3)] * 3
    assert sorted(int(im[0, 0, 0]) for im in images) == [0, 100, 150]  # first, middle, last; never depth
    assert len(calibration_images([aerial_folder], width=64, count=100)) == 10
    with pytest.raises(DataError, match="no such calibration"):
        calibration_images([tmp_path / "missing"], width=64)


def test_int8_model_keeps_the_features_and_records_itself(pilot_onnx, aerial_folder, tmp_path):
    images = calibration_images([aerial_folder], width=64, count=8)
    out = tmp_path / "int8.onnx"
    scores = quantize_model(pilot_onnx, out, images, min_cosine=0.9)
    meta = read_metadata(out)
    assert meta.family == "pilot" and meta.preprocessing["quantization"]["calibration_images"] == 8
    assert {k: round(v, 4) for k, v in scores.items()} == meta.preprocessing["quantization"]["agreement"]
    # Independent check on frames it was not calibrated on: a cosine per pixel of the features.
    held_out = [np.ascontiguousarray(cv2.flip(im, 1)) for im in images]
    again = feature_agreement(pilot_onnx, out, held_out)
    assert min(v for k, v in again.items() if k.startswith("features")) > 0.9
    assert max(v for k, v in again.items() if k.startswith("confidence")) < 0.05
    with pytest.raises(InputError, match="already quantised"):
        quantize_model(out, tmp_path / "twice.onnx", images)


def _other_family_model(path: Path) -> Path:
    import onnx
    from onnx import TensorProto, helper

    from uavloc.model_metadata import ModelMetadata

    x = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, 8, 8])
    y = helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, 8, 8])
    model = helper.make_model(
        helper.make_graph([helper.make_node("Relu", ["image"], ["out"])], "g", [x], [y])
    )
    onnx.helper.set_model_props(model, ModelMetadata(family="detect", inputs=[], outputs=[]).to_props())
    onnx.save(model, str(path))
    return path


def test_refusals_write_nothing(pilot_onnx, aerial_folder, tmp_path):
    other = _other_family_model(tmp_path.parent / f"{tmp_path.name}-detect.onnx")
    images = calibration_images([aerial_folder], width=64, count=4)
    with pytest.raises(ModelFileError, match="agree with the float model only"):
        quantize_model(pilot_onnx, tmp_path / "strict.onnx", images, min_cosine=1.01)
    with pytest.raises(ModelFileError, match="a 'detect' model"):
        quantize_model(other, tmp_path / "det.onnx", images)
    assert list(tmp_path.iterdir()) == []


def test_cli_quantizes_and_reports(pilot_onnx, aerial_folder, tmp_path, capsys):
    from uavloc.cli import main

    out = tmp_path / "q.onnx"
    assert main(["quantize", "--model", str(pilot_onnx), "--out", str(out), "--calibration", str(aerial_folder),
                 "--width", "64", "--count", "4", "--min-cosine", "0.9"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "calibrated on 4 frames at 64x48" in text and "features2: cosine to float" in text
    assert main(["quantize", "--model", str(pilot_onnx), "--out", str(tmp_path / "x.onnx"),
                 "--calibration", str(tmp_path / "none")]) == 2  # fmt: skip
    assert "no such calibration image" in capsys.readouterr().err


def _gemm_model(path: Path, weight: np.ndarray, family: str = "maskrcnn") -> Path:
    """A one-Gemm graph with uavloc metadata: the independent reference is numpy's matmul."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from uavloc.model_metadata import ModelMetadata

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", weight.shape[0]])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", weight.shape[1]])
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["x", "w"], ["y"])], "g", [x], [y],
        initializer=[numpy_helper.from_array(weight.astype(np.float32), "w")],
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    onnx.helper.set_model_props(model, ModelMetadata(family=family, inputs=[], outputs=[]).to_props())
    onnx.save(model, str(path))
    return path


def test_dynamic_int8_matches_a_float64_matmul(tmp_path):
    import onnxruntime as ort

    from uavloc.quantize import quantize_dynamic_model

    rng = np.random.default_rng(0)
    w = rng.normal(size=(64, 32)) * rng.uniform(0.1, 3.0, size=32)  # per-column scales differ
    model = _gemm_model(tmp_path / "gemm.onnx", w)
    info = quantize_dynamic_model(model, tmp_path / "gemm_int8.onnx")
    assert info["quantized_nodes"] == 1 and info["float_nodes"] == 0
    meta = read_metadata(tmp_path / "gemm_int8.onnx")
    assert meta.family == "maskrcnn" and meta.preprocessing["quantization"] == info
    x = rng.normal(size=(16, 64)).astype(np.float32)
    got = ort.InferenceSession(str(tmp_path / "gemm_int8.onnx"), providers=["CPUExecutionProvider"]).run(
        None, {"x": x}
    )[0]
    want = x.astype(np.float64) @ w
    # int8 weights per column and int8 activations per call: about 1% of each column's range
    assert np.abs(got - want).max(axis=0).max() < 0.03 * np.abs(want).max()
    assert np.abs(got - want).mean() > 1e-6  # it is quantised, not the float graph copied
    with pytest.raises(InputError, match="already quantised"):
        quantize_dynamic_model(tmp_path / "gemm_int8.onnx", tmp_path / "twice.onnx")


def test_dynamic_int8_refusals_write_nothing(pilot_onnx, tmp_path, capsys):
    import onnx

    from uavloc.cli import main
    from uavloc.quantize import quantize_dynamic_model

    with pytest.raises(ModelFileError, match="a 'pilot' model.*calibrated static"):
        quantize_dynamic_model(pilot_onnx, tmp_path / "out" / "q.onnx")
    # batched families: a sample's int8 activations would be scaled by its batch mates
    with pytest.raises(ModelFileError, match="a 'segmap' model.*depend on the others"):
        quantize_dynamic_model(
            _gemm_model(tmp_path / "s.onnx", np.eye(4), "segmap"), tmp_path / "out" / "q.onnx"
        )
    relu = onnx.load(str(_other_family_model(tmp_path / "relu.onnx")))
    onnx.helper.set_model_props(
        relu, {**{p.key: p.value for p in relu.metadata_props}, "uavloc.family": "maskrcnn"}
    )
    onnx.save(relu, str(tmp_path / "relu.onnx"))
    with pytest.raises(ModelFileError, match="without MatMul/Gemm"):
        quantize_dynamic_model(tmp_path / "relu.onnx", tmp_path / "out" / "q.onnx")
    assert not list((tmp_path / "out").glob("*"))
    gemm = _gemm_model(tmp_path / "g.onnx", np.eye(8))
    assert main(["quantize", "--dynamic", "--model", str(gemm), "--out", str(tmp_path / "g8.onnx")]) == 0
    assert "1 nodes" in capsys.readouterr().out and (tmp_path / "g8.onnx").is_file()
    assert main(["quantize", "--model", str(gemm), "--out", str(tmp_path / "x.onnx")]) == 2
    assert "--calibration" in capsys.readouterr().err
