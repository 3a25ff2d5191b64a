"""LandNet: Table 1 layout, token grid, FIB/ACFB behaviour and ablations, heads, export parity."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from models.landnet import ACFB, FIB, LandNet, TransformerBlock
from models.registry import create_model
from tests.conftest import TINY_LANDNET_NET


def _tiny(**kw) -> LandNet:
    torch.manual_seed(0)
    return LandNet(**{**TINY_LANDNET_NET, **kw})


def test_table1_layout_and_token_grid():
    net = LandNet(image_size=(224, 224), embed_dim=384, num_heads=6, head_hidden=64)
    assert [len(s) for s in net.stages] == [3, 4, 3, 1]
    widths = [(s[0].body[0][0].out_channels, s[-1].body[2][0].out_channels) for s in net.stages]
    assert widths == [(64, 256), (128, 512), (256, 1024), (256, 1024)]
    assert net.stem[0][0].kernel_size == (7, 7) and net.stem[0][0].stride == (2, 2)
    assert net.patch_embed.kernel_size == (4, 4) and net.patch_embed.stride == (4, 4)
    assert net.grid == (14, 14)  # the paper's 14x14 patches of a 224 image
    f0 = net.stem(torch.zeros(1, 3, 224, 224))
    assert f0.shape == (1, 64, 56, 56)  # 64 channels at 1/4


def test_outputs_and_registry():
    net = create_model("landnet", **TINY_LANDNET_NET).eval()
    out = net(torch.randn(3, 3, 64, 64))
    assert out["position"].shape == (3, 3) and out["quaternion"].shape == (3, 4)
    assert torch.allclose(out["quaternion"].norm(dim=-1), torch.ones(3), atol=1e-6)
    with pytest.raises(ValueError, match="divisible"):
        LandNet(**{**TINY_LANDNET_NET, "embed_dim": 15})
    with pytest.raises(ValueError, match=r"multiples of 32 .* set data.image_size, e.g. \[64, 96\]"):
        LandNet(**{**TINY_LANDNET_NET, "image_size": (65, 96)})
    with pytest.raises(ValueError, match=r"multiples of 64 .* e.g. \[64, 128\]"):  # patch 16: tokens of 64 px
        LandNet(**{**TINY_LANDNET_NET, "image_size": (96, 160), "patch_size": 16})


def test_pre_ln_block_matches_its_equation():
    torch.manual_seed(1)
    blk = TransformerBlock(8, 2).eval()
    z = torch.randn(2, 5, 8)
    h = blk.norm1(z)
    mha = torch.nn.MultiheadAttention(8, 2, batch_first=True).eval()  # torch's reference attention
    mha.in_proj_weight.data.copy_(blk.attn.qkv.weight)
    mha.in_proj_bias.data.copy_(blk.attn.qkv.bias)
    mha.out_proj.weight.data.copy_(blk.attn.proj.weight)
    mha.out_proj.bias.data.copy_(blk.attn.proj.bias)
    z1 = z + mha(h, h, h, need_weights=False)[0]
    want = z1 + blk.mlp(blk.norm2(z1))
    assert torch.allclose(blk(z), want, atol=1e-6)


def test_acfb_against_a_hand_computation():
    torch.manual_seed(2)
    m = ACFB(6, 8).eval()
    x, t = torch.randn(2, 6, 4, 5), torch.randn(2, 8, 3, 3)
    s = torch.sigmoid(
        torch.nn.functional.conv2d(
            torch.cat([x.mean(1, True), x.max(1, True).values], 1),
            m.spatial.weight,
            m.spatial.bias,
            padding=3,
        )
    )
    se = torch.sigmoid(m.se[2](torch.relu(m.se[0](t.mean((2, 3))))))
    want = torch.cat([(x * s).mean((2, 3)), (t * se[:, :, None, None]).mean((2, 3))], 1)
    assert torch.allclose(m(x, t), want, atol=1e-6)
    plain = ACFB(6, 8, attention=False)
    assert torch.allclose(plain(x, t), torch.cat([x.mean((2, 3)), t.mean((2, 3))], 1))


def test_fib_exchanges_both_ways():
    torch.manual_seed(3)
    fib = FIB(6, 8, ratio=4.0).eval()
    torch.nn.init.normal_(fib.to_tokens.weight)
    x, z = torch.randn(1, 6, 8, 8, requires_grad=True), torch.randn(1, 4, 8, requires_grad=True)
    x2, z2 = fib(x, z, (2, 2))
    assert x2.shape == x.shape and z2.shape == z.shape
    gx = torch.autograd.grad(z2.sum(), x, retain_graph=True)[0]  # CNN -> tokens
    gz = torch.autograd.grad(x2.sum(), z)[0]  # tokens -> CNN
    assert gx.abs().sum() > 0 and gz.abs().sum() > 0


def test_without_fib_the_branches_are_independent():
    net = _tiny(fib=False)
    assert net.fibs is None
    x = torch.randn(2, 3, 64, 64)
    out = net.position_head[0].weight.sum() * 0 + net.features(x)[:, : net.fusion.out_dim - 16].sum()
    grads = torch.autograd.grad(out, [net.patch_embed.weight, net.stem[0][0].weight], allow_unused=True)
    assert grads[0] is None or grads[0].abs().sum() == 0  # CNN features do not see the ViT
    assert grads[1].abs().sum() > 0
    with_fib = _tiny()
    g = torch.autograd.grad(with_fib.features(x)[:, :-16].sum(), with_fib.patch_embed.weight)[0]
    assert g.abs().sum() > 0
    assert sum(p.numel() for p in with_fib.parameters()) > sum(p.numel() for p in net.parameters())


def test_fib_gate_at_zero_starts_the_branches_apart_and_learns():
    gated = _tiny(fib_gate_init=0.0)
    x = torch.randn(2, 3, 64, 64)
    cnn_part = gated.features(x)[:, : gated.fusion.out_dim - gated.patch_embed.out_channels].sum()
    g_patch, g_gate = torch.autograd.grad(cnn_part, [gated.patch_embed.weight, gated.fibs[0].gate])
    assert g_patch.abs().sum() == 0  # at init the CNN features do not see the ViT
    assert g_gate.abs().sum() > 0  # ... and the gate gets a gradient to open
    plain = _tiny()  # the paper's FIB: no gate parameters, the token map added in full
    assert all(f.gate is None for f in plain.fibs)
    n_gates = sum(f.gate.numel() for f in gated.fibs)
    assert sum(p.numel() for p in gated.parameters()) == sum(p.numel() for p in plain.parameters()) + n_gates
    with torch.no_grad():
        for fib in gated.fibs:
            fib.gate.fill_(1.0)
    gated.load_state_dict(plain.state_dict(), strict=False)  # same weights, gates open
    gated.eval(), plain.eval()
    assert torch.allclose(gated(x)["position"], plain(x)["position"], atol=1e-5)


@pytest.mark.parametrize("activation", ["relu", "gelu", "leaky_relu"])
def test_head_activation_keeps_a_gradient_below_zero_except_relu(activation):
    net = _tiny(head_activation=activation)
    first = net.position_head[0]
    with torch.no_grad():  # every hidden unit of the position head pre-activated at -1
        first.weight.zero_()
        first.bias.fill_(-1.0)
    net.eval()
    out = net(torch.randn(2, 3, 64, 64))["position"].sum()
    (g,) = torch.autograd.grad(out, [first.bias])
    # ReLU: a unit below zero gets no gradient and stays dead; GELU (-0.083 at -1) and leaky ReLU do not.
    assert (g.abs().sum() == 0) == (activation == "relu")
    with pytest.raises(ValueError, match="model.net.head_activation"):
        _tiny(head_activation="tanh")


def test_table5_sizes_grow():
    sizes = [sum(p.numel() for p in LandNet(image_size=(64, 64), embed_dim=e, num_heads=h, head_hidden=32, stage_blocks=(1, 1, 1, 1)).parameters()) for e, h in ((384, 6), (576, 9), (768, 12))]  # fmt: skip
    assert sizes[0] < sizes[1] < sizes[2]


def test_normalisation_round_trip_and_export_parity(tmp_path):
    from export.onnx_export import export_onnx
    from uavloc.model import load

    net = _tiny(position_mean=[100.0, -20.0, 50.0], position_std=[300.0, 40.0, 20.0], runway={"width_m": 45})
    p = torch.randn(4, 3)
    assert torch.allclose(net.normalize(net.denormalize(p)), p, atol=1e-5)
    path, meta = export_onnx(net, tmp_path / "landnet.onnx", dynamo=False)
    assert meta.parity["passed"] and meta.family == "landnet" and meta.preprocessing["architecture"]["fib"]
    model = load(path, family="landnet")
    x = np.random.default_rng(0).normal(size=(2, 3, 64, 64)).astype(np.float32)
    got = model.run(image=x)
    with torch.no_grad():
        out = net.eval()(torch.from_numpy(x))
    assert np.allclose(got["position"], net.denormalize(out["position"]).numpy(), atol=1e-3)
    assert np.allclose(got["quaternion"], out["quaternion"].numpy(), atol=1e-5)


def test_learned_balance_loss_is_the_paper_formula():
    from train.tasks.landnet import LandNetTask, quaternion_distance

    q = torch.nn.functional.normalize(torch.randn(5, 4), dim=-1)
    assert torch.allclose(quaternion_distance(q, -q), torch.zeros(5), atol=1e-6)  # q and -q: one rotation
    net = _tiny(position_mean=[10.0, 0.0, 5.0], position_std=[100.0, 10.0, 20.0])
    task = LandNetTask(net, optimizer=lambda params: torch.optim.SGD(params, 0.1), sx=3.0, sq=0.5)
    out = {"position": torch.randn(5, 3), "quaternion": q}
    batch = {
        "position": torch.randn(5, 3) * 50,
        "quaternion": torch.nn.functional.normalize(torch.randn(5, 4), dim=-1),
    }
    got = task.losses(out, batch)
    lx = ((out["position"] - (batch["position"] - net.position_mean) / net.position_std).norm(dim=1)).mean()
    lq = torch.minimum((batch["quaternion"] - q).norm(dim=1), (batch["quaternion"] + q).norm(dim=1)).mean()
    want = lx * np.exp(-3.0) + 3.0 + lq * np.exp(-0.5) + 0.5
    assert torch.allclose(got["loss"], want.float(), atol=1e-5)
    assert task.sx.requires_grad and any(p is task.sx for p in task.parameters())
