"""MobileOne-UNet: Table 1 shapes, unit features, confidences in (0,1), reparameterisation, ONNX at other sizes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from export import export_onnx
from models import create_model


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    model = create_model("mobileone_unet", export_size=(64, 64))
    model.train()
    with torch.no_grad():  # non-trivial batch-norm statistics
        for _ in range(2):
            model(torch.rand(2, 3, 64, 64))
    return model.eval()


def test_pyramid_matches_table1(net):
    out = net(torch.rand(2, 3, 96, 128))
    assert [tuple(f.shape) for f, _ in out] == [(2, 32, 24, 32), (2, 32, 48, 64), (2, 32, 96, 128)]
    assert [tuple(c.shape) for _, c in out] == [(2, 1, 24, 32), (2, 1, 48, 64), (2, 1, 96, 128)]
    assert [b.convs[0][0].out_channels for b in net.decoder] == [128, 64, 32]
    for f, c in out:
        torch.testing.assert_close(f.norm(dim=1), torch.ones_like(f[:, 0]), rtol=1e-5, atol=1e-5)
        assert (c >= 0).all() and (c <= 1).all()


def test_reparameterised_network_equals_the_training_one(net):
    x = torch.rand(1, 3, 64, 96)
    fused = net.export_module()
    with torch.no_grad():
        want = [t for pair in net(x) for t in pair]
        got = fused(x)
    for w, g in zip(want, got):
        assert ((w - g).abs().max() / w.abs().max()).item() < 1e-5
    assert not any(type(m).__name__ == "MobileOneBlock" and m.reparam_conv is None for m in fused.modules())


def test_onnx_export_is_dynamic_in_height_and_width(net, tmp_path):
    import onnxruntime as ort

    path, meta = export_onnx(net, tmp_path / "pilot.onnx", dynamo=False)
    assert meta.family == "pilot" and meta.parity["passed"]
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).random((1, 3, 40, 72), dtype=np.float32)
    outputs = session.run(None, {"image": x})
    with torch.no_grad():
        want = [t.numpy() for pair in net(torch.from_numpy(x)) for t in pair]
    for g, w in zip(outputs, want):
        np.testing.assert_allclose(g, w, rtol=1e-3, atol=2e-4)


def test_per_image_norm_undoes_a_uniform_fog_and_a_dark_exposure():
    """Fog as a blend towards a grey airlight and night as a dark exposure are affine in the image:
    per_image normalisation gives the encoder the clear frame's input for both (a numpy reference)."""
    net = create_model("mobileone_unet", export_size=(32, 32), input_norm="per_image", input_clip=50.0)
    rng = np.random.default_rng(1)
    clear = rng.random((1, 3, 32, 48), dtype=np.float32)
    fog = 0.3 * clear + 0.7 * np.array([0.8, 0.8, 0.85], np.float32).reshape(1, 3, 1, 1)
    night = 0.05 * clear
    centred = clear - clear.mean(axis=(2, 3), keepdims=True)
    want = centred / np.sqrt((centred.astype(np.float64) ** 2).mean())
    for image in (clear, fog, night):
        got = net.normalize(torch.from_numpy(image)).numpy()
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)


def test_per_image_norm_clips_bright_outliers_and_rejects_unknown_modes():
    net = create_model("mobileone_unet", export_size=(32, 32), input_norm="per_image", input_clip=5.0)
    image = torch.zeros(1, 3, 32, 32)
    image[..., 0, 0] = 1.0  # one lamp in a black frame
    out = net.normalize(image)
    assert out.abs().max().item() == pytest.approx(5.0)
    assert torch.isfinite(net.normalize(torch.zeros(1, 3, 8, 8))).all()  # a constant frame stays finite
    with pytest.raises(ValueError, match="input_norm"):
        create_model("mobileone_unet", input_norm="imagenet_ish")


def test_per_image_norm_exports_with_dynamic_size(tmp_path):
    import onnxruntime as ort

    torch.manual_seed(0)
    net = create_model("mobileone_unet", export_size=(64, 64), input_norm="per_image").eval()
    path, meta = export_onnx(net, tmp_path / "pilot_norm.onnx", dynamo=False)
    assert meta.parity["passed"] and meta.preprocessing["input_norm"] == "per_image"
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = 0.1 * np.random.default_rng(2).random((1, 3, 40, 72), dtype=np.float32)
    with torch.no_grad():
        want = [t.numpy() for pair in net(torch.from_numpy(x)) for t in pair]
    for g, w in zip(session.run(None, {"image": x}), want):
        np.testing.assert_allclose(g, w, rtol=1e-3, atol=2e-4)
