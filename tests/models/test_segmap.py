"""SegMap network: shapes, the segmappy loss against a float64 formula, layouts, registry, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from models import create_model, list_models
from train.tasks.segmap import weighted_reconstruction_bce

TINY = dict(
    n_classes=6,
    voxels=(8, 8, 4),
    conv_channels=(4, 8, 8),
    dense_units=32,
    descriptor_dim=16,
    decoder_channels=4,
)


def test_registry_and_shapes():
    assert "segmap_cnn" in list_models()
    net = create_model("segmap_cnn", **TINY)
    out = net(*net.random_export_inputs(3, torch.Generator().manual_seed(0)))
    assert out["descriptor"].shape == (3, 16) and out["logits"].shape == (3, 6)
    assert out["reconstruction_logits"].shape == (3, 1, 8, 8, 4)
    assert torch.all(out["descriptor"] >= 0)  # ReLU descriptor, as segmappy
    with pytest.raises(KeyError, match="did you mean segmap_cnn"):
        create_model("segmap_cn", **TINY)


def test_default_architecture_is_segmappys():
    net = create_model("segmap_cnn", n_classes=10)
    convs = [m for m in net.encoder.modules() if isinstance(m, torch.nn.Conv3d)]
    assert [c.out_channels for c in convs] == [32, 64, 64] and all(c.kernel_size == (3, 3, 3) for c in convs)
    assert net.dense[0].in_features == 64 * 8 * 8 * 4 + 3 and net.dense[0].out_features == 512
    assert net.descriptor[0].out_features == 64
    assert net.decoder_dense[0].out_features == 8192  # 8x8x4x32, as segmappy's dec_dense1


def test_weighted_bce_matches_segmappys_formula_in_float64():
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(4, 1, 8, 8, 4))
    target = (rng.random(logits.shape) < 0.1).astype(np.float64)
    p = 1 / (1 + np.exp(-logits))
    want = -np.mean(0.9 * target * np.log(p) + 0.1 * (1 - target) * np.log(1 - p))
    got = weighted_reconstruction_bce(torch.from_numpy(logits), torch.from_numpy(target), 0.9)
    assert got.item() == pytest.approx(want, rel=1e-10)


def test_channels_last_equals_contiguous_layout():
    torch.manual_seed(0)
    a = create_model("segmap_cnn", channels_last=True, **TINY).eval()
    b = create_model("segmap_cnn", channels_last=False, **TINY).eval()
    b.load_state_dict(a.state_dict())
    x = a.random_export_inputs(2, torch.Generator().manual_seed(1))
    with torch.no_grad():
        torch.testing.assert_close(a(*x)["descriptor"], b(*x)["descriptor"], rtol=1e-5, atol=1e-6)


def test_gradients_reach_every_parameter():
    net = create_model("segmap_cnn", **TINY).train()
    out = net(*net.random_export_inputs(4, torch.Generator().manual_seed(2)))
    (out["logits"].sum() + out["reconstruction_logits"].sum()).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n_classes=1), "n_classes"),
        (dict(n_classes=4, voxels=(10, 8, 4)), "divisible by 4"),
        (dict(n_classes=4, conv_channels=(4, 4)), "3 channel"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        create_model("segmap_cnn", **kwargs)
