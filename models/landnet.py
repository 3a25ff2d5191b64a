"""LandNet (papers/004): CNN + ViT absolute camera pose regression for fixed-wing approach and landing.

Layout (paper Sec. 3, Fig. 5):

* Initial convolution block: 7x7 stride 2 + 3x3 stride 2 conv (BN, ReLU), ``stem_channels`` (64) at 1/4.
* CNN branch: four stages of ResNet bottlenecks (1x1 down, 3x3, 1x1 up, residual) as Table 1:
  64/256 x3 (1/4), 128/512 x4 (1/8), 256/1024 x3 (1/16), 256/1024 x1 (1/32). ``cnn_width`` scales the
  first stage (Table 5 varies it: 64, 128, 256) and the later stages with it.
* ViT branch: a 4x4 stride-4 conv patch embedding of the initial features (a 224 image gives the
  paper's 14x14 tokens), learned position embeddings, pre-LN transformer blocks
  (``z = MHSA(LN z) + z; z = MLP(LN z) + z``), ``vit_depths[i]`` blocks beside CNN stage ``i``;
  embed dim / heads configurable (Table 5: 384/6, 576/9, 768/12).
* FIB after every stage (Sec. 3.5, Fig. 8): CNN -> transformer by average-pooling the feature map to
  the token grid, concatenating it with the tokens and projecting back to the embedding (residual);
  transformer -> CNN by a 1x1 conv (+BN, ReLU) of the token map to the stage's channels, upsampled
  to its size and added element-wise. ``fib=False`` (Table 6 ablation) runs the branches apart.
  ``fib_gate_init`` (not in the paper; off by default) scales that addition by a learned per-channel
  gate started at the given value (CaiT's LayerScale): at 0 the network starts as the two branches
  apart (the other direction is zero-initialised already) and learns how much the tokens add.
* ACFB (Sec. 3.6, Fig. 9): spatial attention ``sigmoid(conv([mean_c, max_c]))`` on the CNN map, SE
  channel attention on the token map, both globally pooled and concatenated. ``acfb=False`` (Table 6
  ablation) concatenates the pooled maps without the attention.
* Two MLP heads: position (3, normalised) and orientation quaternion (4, unit norm).

The network regresses the camera centre in the runway frame, normalised by the training set's mean
and standard deviation (``position_mean``/``position_std`` buffers), and ``R_wc`` (camera -> runway
frame) as a quaternion (w, x, y, z). The exported graph de-normalises, so the ONNX model returns
metres in the runway frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from models.export_api import ExportSpec
from models.registry import register_model
from uavloc.model_metadata import TensorSpec

FAMILY = "landnet"
# ImageNet statistics: the same normalisation in training and at run time (carried in the metadata).
IMAGE_MEAN = (0.485, 0.456, 0.406)
IMAGE_STD = (0.229, 0.224, 0.225)


def _conv_bn(c_in: int, c_out: int, k: int, stride: int = 1, relu: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = [
        nn.Conv2d(c_in, c_out, k, stride=stride, padding=k // 2, bias=False),
        nn.BatchNorm2d(c_out),
    ]
    if relu:
        layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class Bottleneck(nn.Module):
    """ResNet bottleneck: 1x1 (width) -> 3x3 (width, stride) -> 1x1 (out) + residual (1x1 conv when shapes change)."""

    def __init__(self, c_in: int, width: int, c_out: int, stride: int = 1):
        super().__init__()
        self.body = nn.Sequential(
            _conv_bn(c_in, width, 1),
            _conv_bn(width, width, 3, stride),
            _conv_bn(width, c_out, 1, relu=False),
        )
        self.shortcut = (
            _conv_bn(c_in, c_out, 1, stride, relu=False) if (stride != 1 or c_in != c_out) else nn.Identity()
        )
        nn.init.zeros_(self.body[2][1].weight)  # zero-init the last BN: each block starts as identity

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.body(x) + self.shortcut(x))


class MultiHeadSelfAttention(nn.Module):
    """``Concat(head_1..h) W_O`` with ``head_i = softmax(Q K^T / sqrt(d)) V`` (paper Eqs. 10-11), fused qkv."""

    def __init__(self, dim: int, heads: int, dropout: float = 0.0):
        super().__init__()
        self.heads = int(heads)
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.dropout = float(dropout)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        b, k, c = z.shape
        q, key, v = self.qkv(z).reshape(b, k, 3, self.heads, c // self.heads).permute(2, 0, 3, 1, 4).unbind(0)
        out = F.scaled_dot_product_attention(q, key, v, dropout_p=self.dropout if self.training else 0.0)
        return self.proj(out.transpose(1, 2).reshape(b, k, c))


class TransformerBlock(nn.Module):
    """Pre-LN ViT block: ``z = MHSA(LN z) + z; z = MLP(LN z) + z`` (paper Eq. 12)."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = MultiHeadSelfAttention(dim, heads, dropout)
        self.norm2 = nn.LayerNorm(dim)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, dim),
            nn.Dropout(dropout),
        )

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        z = z + self.attn(self.norm1(z))
        return z + self.mlp(self.norm2(z))


class FIB(nn.Module):
    """Feature Interactive Block between a CNN map ``[B,C,H,W]`` and tokens ``[B,K,E]`` on an ``(h, w)`` grid.

    ``ratio`` = CNN resolution / token resolution (4, 2, 1 or 1/2 for the four stages), fixed at
    construction so that the graph has static pooling/upsampling factors (ONNX-friendly).
    """

    def __init__(self, channels: int, dim: int, ratio: float = 1.0, gate_init: float | None = None):
        super().__init__()
        self.ratio = float(ratio)
        # Without a gate, the random token map is added at full strength from the first step, on top
        # of bottlenecks that start as the identity (zero-init last BN).
        self.gate = (
            nn.Parameter(torch.full((1, channels, 1, 1), float(gate_init))) if gate_init is not None else None
        )
        self.cnn_norm = nn.LayerNorm(channels)
        self.to_tokens = nn.Linear(dim + channels, dim)  # concatenation -> embedding
        self.to_cnn = nn.Sequential(
            nn.Conv2d(dim, channels, 1, bias=False), nn.BatchNorm2d(channels), nn.ReLU()
        )
        nn.init.zeros_(self.to_tokens.weight)
        nn.init.zeros_(self.to_tokens.bias)

    def _resize(self, x: torch.Tensor, factor: float) -> torch.Tensor:
        if factor == 1.0:
            return x
        if factor > 1.0:
            return F.interpolate(x, scale_factor=factor, mode="bilinear", align_corners=False)
        k = int(round(1.0 / factor))
        return F.avg_pool2d(x, k, k)

    def forward(
        self, x: torch.Tensor, z: torch.Tensor, grid: tuple[int, int]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        h, w = grid
        # transformer -> CNN: token map, 1x1 conv to the channels, upsampled, added.
        tmap = z.transpose(1, 2).reshape(z.shape[0], z.shape[2], h, w)
        injected = self._resize(self.to_cnn(tmap), self.ratio)
        x_new = x + (injected if self.gate is None else self.gate * injected)
        # CNN -> transformer: pooled to the token grid (upsampled when coarser), concatenated.
        local = self.cnn_norm(self._resize(x, 1.0 / self.ratio).flatten(2).transpose(1, 2))
        z_new = z + self.to_tokens(torch.cat([z, local], dim=-1))
        return x_new, z_new


class ACFB(nn.Module):
    """Attentional ConvTrans Fusion Block: spatial attention on the CNN map, SE on the token map, concat."""

    def __init__(self, channels: int, dim: int, kernel: int = 7, se_ratio: int = 16, attention: bool = True):
        super().__init__()
        self.attention = bool(attention)
        self.spatial = nn.Conv2d(2, 1, kernel, padding=kernel // 2)
        r = max(dim // se_ratio, 4)
        self.se = nn.Sequential(nn.Linear(dim, r), nn.ReLU(inplace=True), nn.Linear(r, dim))
        self.out_dim = channels + dim

    def forward(self, x: torch.Tensor, tmap: torch.Tensor) -> torch.Tensor:
        if self.attention:
            s = torch.cat([x.mean(1, keepdim=True), x.amax(1, keepdim=True)], dim=1)
            x = x * torch.sigmoid(self.spatial(s))
            c = torch.sigmoid(self.se(tmap.mean((2, 3))))
            tmap = tmap * c[:, :, None, None]
        return torch.cat([x.mean((2, 3)), tmap.mean((2, 3))], dim=1)


# Hidden activations of the pose heads. ReLU is the paper's; most hidden units end up below zero on
# every frame (docs/landnet.md "A second seed on 59 approaches": 254 of 256 in the position head of a
# failed PoseNet run), and behind a ReLU they get no gradient again. Behind GELU / leaky ReLU they do.
HEAD_ACTIVATIONS = {"relu": nn.ReLU, "gelu": nn.GELU, "leaky_relu": nn.LeakyReLU}


def mlp_head(c_in: int, hidden: int, c_out: int, dropout: float, activation: str = "relu") -> nn.Sequential:
    """Linear -> activation -> dropout -> linear; ``activation`` one of ``HEAD_ACTIVATIONS``."""
    if activation not in HEAD_ACTIVATIONS:
        raise ValueError(
            f"head_activation {activation!r}: choose one of {', '.join(HEAD_ACTIVATIONS)} (model.net.head_activation)"
        )
    return nn.Sequential(
        nn.Linear(c_in, hidden), HEAD_ACTIVATIONS[activation](), nn.Dropout(dropout), nn.Linear(hidden, c_out)
    )


class PoseRegressorMixin:
    """Shared by LandNet and PoseNet: de-normalisation buffers, the export hooks, the input spec."""

    family = FAMILY
    image_size: tuple[int, int]  # (height, width)

    def _init_pose_buffers(self, position_mean: Sequence[float] | None, position_std: Sequence[float] | None):
        mean = torch.tensor(list(position_mean) if position_mean is not None else [0.0, 0.0, 0.0])
        std = torch.tensor(list(position_std) if position_std is not None else [1.0, 1.0, 1.0])
        if mean.shape != (3,) or std.shape != (3,) or bool((std <= 0).any()):
            raise ValueError(
                f"position_mean/position_std must be 3 numbers (std > 0), got {mean.tolist()} / {std.tolist()}"
            )
        self.register_buffer("position_mean", mean.float())
        self.register_buffer("position_std", std.float())

    @staticmethod
    def _outputs(position: torch.Tensor, quat: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"position": position, "quaternion": F.normalize(quat, dim=-1)}

    def denormalize(self, position: torch.Tensor) -> torch.Tensor:
        return position * self.position_std + self.position_mean

    def normalize(self, position: torch.Tensor) -> torch.Tensor:
        return (position - self.position_mean) / self.position_std

    def example_inputs(self, batch_size: int = 2) -> torch.Tensor:
        return torch.zeros(batch_size, 3, *self.image_size)

    # --- export protocol (models.export_api.ExportableModel) ---
    def export_module(self) -> nn.Module:
        return PoseExportModule(self).eval()

    def export_spec(self) -> ExportSpec:
        h, w = self.image_size
        return ExportSpec(
            family=FAMILY,
            inputs=[
                TensorSpec("image", ["batch", 3, h, w], "float32", (-10.0, 10.0), "RGB, (x/255 - mean) / std")
            ],
            outputs=[
                TensorSpec(
                    "position", ["batch", 3], "float32", None, "camera centre in the runway ENU frame, m"
                ),
                TensorSpec(
                    "quaternion", ["batch", 4], "float32", (-1.0, 1.0), "R_wc (camera -> runway ENU), w x y z"
                ),
            ],
            atol=2e-3,
            rtol=1e-3,
            normalization={"mean": list(IMAGE_MEAN), "std": list(IMAGE_STD), "scale": 1.0 / 255.0},
            preprocessing={
                "resize": [w, h],
                "color": "RGB",
                "architecture": self.architecture,
                "runway": dict(getattr(self, "runway", None) or {}),
            },
        )

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor]:
        return (torch.randn(batch_size, 3, *self.image_size, generator=generator).clamp_(-3, 3),)


class PoseExportModule(nn.Module):
    """Exported graph: normalised image -> (position in metres, unit quaternion)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(image)
        return self.net.denormalize(out["position"]), out["quaternion"]


@register_model("landnet")
class LandNet(PoseRegressorMixin, nn.Module):
    """CNN + ViT pose regressor; ``forward(image)`` -> ``{"position": [B,3] normalised, "quaternion": [B,4]}``."""

    def __init__(
        self,
        image_size: Sequence[int] = (224, 224),
        stem_channels: int = 64,
        cnn_width: int = 64,
        stage_blocks: Sequence[int] = (3, 4, 3, 1),
        stage_widths: Sequence[int] | None = None,
        expansion: int = 4,
        embed_dim: int = 384,
        num_heads: int = 6,
        vit_depths: Sequence[int] = (1, 1, 1, 1),
        mlp_ratio: float = 4.0,
        patch_size: int = 4,
        fib: bool = True,
        acfb: bool = True,
        fib_gate_init: float | None = None,
        head_hidden: int = 1024,
        head_activation: str = "relu",
        dropout: float = 0.1,
        attn_dropout: float = 0.0,
        position_mean: Sequence[float] | None = None,
        position_std: Sequence[float] | None = None,
        runway: dict | None = None,
    ):
        super().__init__()
        self.image_size = (int(image_size[0]), int(image_size[1]))
        h, w = self.image_size
        if h % (4 * patch_size) or w % (4 * patch_size) or h % 32 or w % 32:
            step = math.lcm(32, 4 * patch_size)
            raise ValueError(
                f"image_size {list(image_size)} must be multiples of {step} (32 and 4*patch_size); "
                f"fix: set data.image_size, e.g. [{max(step, h // step * step)}, {max(step, w // step * step)}]"
            )
        if embed_dim % num_heads:
            raise ValueError(f"embed_dim {embed_dim} must be divisible by num_heads {num_heads}")
        if len(stage_blocks) != 4 or len(vit_depths) != 4:
            raise ValueError("stage_blocks and vit_depths list 4 stages (Table 1)")
        # Table 1 widths 64/128/256/256 follow the first stage's width (Table 5 scales it).
        widths = (
            list(stage_widths)
            if stage_widths is not None
            else [cnn_width, 2 * cnn_width, 4 * cnn_width, 4 * cnn_width]
        )
        self.architecture = {
            "name": "landnet", "image_size": list(self.image_size), "stem_channels": stem_channels,
            "stage_widths": widths, "stage_blocks": list(stage_blocks), "embed_dim": embed_dim,
            "num_heads": num_heads, "vit_depths": list(vit_depths), "fib": bool(fib), "acfb": bool(acfb),
            "fib_gate_init": fib_gate_init,
        }  # fmt: skip
        self.runway = dict(runway or {})
        self.fib_enabled = bool(fib)
        self.stem = nn.Sequential(
            _conv_bn(3, stem_channels, 7, 2), _conv_bn(stem_channels, stem_channels, 3, 2)
        )
        self.stages = nn.ModuleList()
        c_in = stem_channels
        outs = []
        for i, (width, blocks) in enumerate(zip(widths, stage_blocks)):
            c_out = width * expansion
            layers = [
                Bottleneck(c_in if j == 0 else c_out, width, c_out, 2 if (i > 0 and j == 0) else 1)
                for j in range(blocks)
            ]
            self.stages.append(nn.Sequential(*layers))
            outs.append(c_out)
            c_in = c_out
        self.grid = (h // 4 // patch_size, w // 4 // patch_size)
        self.patch_embed = nn.Conv2d(stem_channels, embed_dim, patch_size, stride=patch_size)
        self.pos_embed = nn.Parameter(torch.zeros(1, self.grid[0] * self.grid[1], embed_dim))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        self.vit_stages = nn.ModuleList(
            nn.Sequential(
                *[TransformerBlock(embed_dim, num_heads, mlp_ratio, attn_dropout) for _ in range(d)]
            )
            for d in vit_depths
        )
        token_stride = 4 * patch_size
        ratios = [token_stride / (4 * 2**i) for i in range(4)]  # stage strides 4, 8, 16, 32
        self.fibs = (
            nn.ModuleList(FIB(c, embed_dim, r, fib_gate_init) for c, r in zip(outs, ratios)) if fib else None
        )
        self.vit_norm = nn.LayerNorm(embed_dim)
        self.fusion = ACFB(outs[-1], embed_dim, attention=acfb)
        self.position_head = mlp_head(self.fusion.out_dim, head_hidden, 3, dropout, head_activation)
        self.orientation_head = mlp_head(self.fusion.out_dim, head_hidden, 4, dropout, head_activation)
        with torch.no_grad():  # start at the identity quaternion's neighbourhood, not at random
            self.orientation_head[-1].bias.copy_(torch.tensor([1.0, 0.0, 0.0, 0.0]))
        self._init_pose_buffers(position_mean, position_std)

    def features(self, image: torch.Tensor) -> torch.Tensor:
        """Fused ACFB feature vector ``[B, C_cnn + E]``."""
        f0 = self.stem(image)
        z = self.patch_embed(f0).flatten(2).transpose(1, 2) + self.pos_embed
        x = f0
        for i, (stage, vit) in enumerate(zip(self.stages, self.vit_stages)):
            x = stage(x)
            z = vit(z)
            if self.fibs is not None:
                x, z = self.fibs[i](x, z, self.grid)
        z = self.vit_norm(z)
        tmap = z.transpose(1, 2).reshape(z.shape[0], z.shape[2], *self.grid)
        return self.fusion(x, tmap)

    def forward(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.features(image)
        return self._outputs(self.position_head(f), self.orientation_head(f))
