"""uavloc.model: open exported files, validate inputs, refuse other families and foreign files."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from export import export_onnx
from models import create_model
from uavloc import model as runtime_model
from uavloc.errors import InputError, ModelFileError

TINY = dict(
    n_classes=5,
    voxels=(8, 8, 4),
    conv_channels=(4, 8, 8),
    dense_units=32,
    descriptor_dim=16,
    decoder_channels=4,
)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    net = create_model("segmap_cnn", **TINY).eval()
    path, _ = export_onnx(net, tmp_path_factory.mktemp("onnx") / "segmap.onnx", dynamo=False)
    return path, net


def test_load_runs_and_matches_torch(exported):
    path, net = exported
    model = runtime_model.load(path, family="segmap")
    voxels, scales = net.random_export_inputs(5, torch.Generator().manual_seed(0))
    out = model.run(voxels=voxels.numpy(), scales=scales.numpy().astype(np.float64))  # float64 is cast
    with torch.no_grad():
        np.testing.assert_allclose(
            out["descriptor"], net.describe(voxels, scales).numpy(), rtol=1e-4, atol=1e-5
        )
    assert model.family == "segmap"


def test_wrong_family_is_refused_with_the_fix(exported):
    path, _ = exported
    with pytest.raises(ModelFileError, match=r"'segmap' model, expected 'yolo'"):
        runtime_model.load(path, family="yolo")


@pytest.mark.parametrize(
    ("inputs", "message"),
    [
        (dict(voxels=np.zeros((2, 1, 8, 8, 5), np.float32), scales=np.ones((2, 3))), "axis 4 must be 4"),
        (dict(voxels=np.zeros((2, 8, 8, 4), np.float32), scales=np.ones((2, 3))), "must have shape"),
        (dict(voxels=np.full((2, 1, 8, 8, 4), np.nan, np.float32), scales=np.ones((2, 3))), "NaN"),
        (dict(voxels=np.full((2, 1, 8, 8, 4), 3.0, np.float32), scales=np.ones((2, 3))), r"\[0.0, 1.0\]"),
        (dict(voxels=np.zeros((2, 1, 8, 8, 4), np.float32)), "missing"),
        (dict(voxels=np.zeros((2, 1, 8, 8, 4), np.float32), scales=np.ones((3, 3))), "batch size"),
        (dict(voxels=np.array([["a"]]), scales=np.ones((2, 3))), "numeric"),
    ],
)
def test_bad_inputs_get_one_line_errors(exported, inputs, message):
    model = runtime_model.load(exported[0])
    with pytest.raises(InputError, match=message) as info:
        model.run(inputs)
    assert "\n" not in str(info.value)


def test_missing_corrupt_and_foreign_files(tmp_path):
    with pytest.raises(ModelFileError, match="no such model file"):
        runtime_model.load(tmp_path / "nope.onnx")
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"\x00not an onnx file at all" * 10)
    with pytest.raises(ModelFileError, match="not a readable ONNX file|no uavloc metadata"):
        runtime_model.load(corrupt)
    foreign = tmp_path / "foreign.onnx"
    torch.onnx.export(torch.nn.Linear(3, 2), (torch.zeros(1, 3),), str(foreign), dynamo=False)
    assert onnx.load(str(foreign)).graph.node  # a valid ONNX file, just not ours
    with pytest.raises(ModelFileError, match="no uavloc metadata"):
        runtime_model.load(foreign)
