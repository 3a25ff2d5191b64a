"""The one export path: ONNX checks, parity in onnxruntime on fresh inputs, metadata, atomic write."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from export import ExportParityError, check_parity, export_onnx
from models import create_model
from uavloc.model_metadata import ModelMetadata

TINY = dict(
    n_classes=5,
    voxels=(8, 8, 4),
    conv_channels=(4, 8, 8),
    dense_units=32,
    descriptor_dim=16,
    decoder_channels=4,
)


@pytest.fixture(scope="module")
def tiny_net():
    torch.manual_seed(0)
    net = create_model("segmap_cnn", **TINY)
    # Non-trivial batch-norm statistics, so eval-mode export is really exercised.
    net.train()
    with torch.no_grad():
        for _ in range(3):
            net(*net.random_export_inputs(8, torch.Generator().manual_seed(1)))
    return net.eval()


@pytest.mark.parametrize("dynamo", [False, True])
def test_export_writes_checked_model_with_metadata(tiny_net, tmp_path, dynamo):
    path, metadata = export_onnx(
        tiny_net, tmp_path / "m.onnx", dynamo=dynamo, model_name="tiny", git_commit="abc"
    )
    proto = onnx.load(str(path))
    onnx.checker.check_model(proto, full_check=True)
    read = ModelMetadata.from_props({p.key: p.value for p in proto.metadata_props})
    assert read.family == "segmap" and read.model_name == "tiny" and read.git_commit == "abc"
    assert [t.name for t in read.inputs] == ["voxels", "scales"]
    assert read.inputs[0].shape == ["batch", 1, 8, 8, 4]
    assert read.preprocessing["voxels"] == [8, 8, 4]
    assert read.parity["passed"] and read.parity["batch_size"] == 3
    assert read.parity["max_abs"]["descriptor"] < 1e-4
    assert not list(tmp_path.glob("*.tmp"))  # the temporary file was renamed, not left behind


def test_exported_graph_matches_torch_at_other_batch_sizes(tiny_net, tmp_path):
    import onnxruntime as ort

    path, _ = export_onnx(tiny_net, tmp_path / "m.onnx", dynamo=False)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for batch in (1, 7):
        voxels, scales = tiny_net.random_export_inputs(batch, torch.Generator().manual_seed(batch))
        (got,) = session.run(["descriptor"], {"voxels": voxels.numpy(), "scales": scales.numpy()})
        with torch.no_grad():
            want = tiny_net.describe(voxels, scales).numpy()
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_parity_check_detects_a_different_graph(tiny_net, tmp_path):
    path, _ = export_onnx(tiny_net, tmp_path / "m.onnx", dynamo=False)
    other = create_model("segmap_cnn", **TINY).eval()  # other weights
    inputs = other.random_export_inputs(4, torch.Generator().manual_seed(3))
    report = check_parity(other.export_module(), onnx.load(str(path)), other.export_spec(), inputs)
    assert not report.passed and report.max_abs["descriptor"] > 1e-3


def test_export_refuses_when_parity_fails(tiny_net, tmp_path, monkeypatch):
    spec = tiny_net.export_spec()
    spec.atol, spec.rtol = -1.0, 0.0  # an impossible tolerance: the check must fail and nothing be written
    monkeypatch.setattr(type(tiny_net), "export_spec", lambda self: spec)
    with pytest.raises(ExportParityError, match="differs from PyTorch"):
        export_onnx(tiny_net, tmp_path / "m.onnx", dynamo=False)
    assert not (tmp_path / "m.onnx").exists()


def test_export_refuses_non_exportable_module(tmp_path):
    with pytest.raises(TypeError, match="ExportableModel"):
        export_onnx(torch.nn.Linear(2, 2), tmp_path / "x.onnx")
