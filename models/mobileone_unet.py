"""PiLoT's feature extractor: MobileOne-S0 encoder (strides 2/4/8) + U-Net decoder 128/64/32 with, per
level, a 3x3 projection to ``feature_dim`` channels and a 1x1+sigmoid confidence head (papers/000 Table 1).

Output: a coarse-to-fine pyramid [(features 1/4, confidence 1/4), (1/2), (1)]; features are L2-unit
per pixel so feature-metric costs are comparable across images and levels.
"""

from __future__ import annotations

from collections.abc import Sequence

import timm
import torch
import torch.nn.functional as F
from torch import nn

from models.export_api import ExportSpec
from models.registry import register_model
from uavloc.model_metadata import TensorSpec

FAMILY = "pilot"
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
INPUT_NORMS = ("dataset", "per_image")


def _conv_bn_relu(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)
    )


class DecoderBlock(nn.Module):
    """2x bilinear upsample, optional skip concatenation, two 3x3 conv-BN-ReLU."""

    def __init__(self, c_in: int, c_skip: int, c_out: int):
        super().__init__()
        self.convs = nn.Sequential(_conv_bn_relu(c_in + c_skip, c_out), _conv_bn_relu(c_out, c_out))

    def forward(self, x: torch.Tensor, skip: torch.Tensor | None) -> torch.Tensor:
        size = skip.shape[-2:] if skip is not None else (x.shape[-2] * 2, x.shape[-1] * 2)
        x = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
        if skip is not None:
            x = torch.cat([x, skip], dim=1)
        return self.convs(x)


class PyramidExport(nn.Module):
    """Exported graph: image [B,3,H,W] in [0,1] -> f0, c0, f1, c1, f2, c2."""

    def __init__(self, net: MobileOneUNet):
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(t for pair in self.net(image) for t in pair)


@register_model("mobileone_unet")
class MobileOneUNet(nn.Module):
    """image [B,3,H,W] RGB in [0,1] (H, W multiples of 8) -> [(f, c)] coarse (1/4) to fine (1)."""

    family = FAMILY

    def __init__(
        self,
        encoder: str = "mobileone_s0",
        pretrained_path: str | None = None,
        decoder_channels: Sequence[int] = (128, 64, 32),
        feature_dim: int = 32,
        mean: Sequence[float] = IMAGENET_MEAN,
        std: Sequence[float] = IMAGENET_STD,
        export_size: Sequence[int] = (256, 256),
        input_norm: str = "dataset",
        input_clip: float = 5.0,
    ):
        super().__init__()
        if input_norm not in INPUT_NORMS:
            raise ValueError(f"input_norm={input_norm!r}: choose one of {INPUT_NORMS}")
        kwargs = {}
        if pretrained_path:  # local weights only: nothing is downloaded
            kwargs = dict(pretrained=True, pretrained_cfg_overlay=dict(file=str(pretrained_path)))
        self.encoder = timm.create_model(encoder, features_only=True, out_indices=(0, 1, 2), **kwargs)
        c1, c2, c3 = self.encoder.feature_info.channels()
        if self.encoder.feature_info.reduction() != [2, 4, 8]:
            raise ValueError(
                f"encoder {encoder} must give strides 2/4/8, got {self.encoder.feature_info.reduction()}"
            )
        d1, d2, d3 = (int(c) for c in decoder_channels)
        self.decoder = nn.ModuleList(
            [DecoderBlock(c3, c2, d1), DecoderBlock(d1, c1, d2), DecoderBlock(d2, 0, d3)]
        )
        self.projections = nn.ModuleList([nn.Conv2d(d, feature_dim, 3, padding=1) for d in (d1, d2, d3)])
        self.confidences = nn.ModuleList([nn.Conv2d(d, 1, 1) for d in (d1, d2, d3)])
        for head in self.confidences:  # start at confidence ~0.5 everywhere instead of a saturated sigmoid
            nn.init.normal_(head.weight, std=1e-3)
            nn.init.zeros_(head.bias)
        self.register_buffer("mean", torch.tensor(mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, 3, 1, 1), persistent=False)
        self.feature_dim = int(feature_dim)
        self.export_size = tuple(int(s) for s in export_size)
        self.encoder_name = encoder
        self.input_norm = input_norm
        self.input_clip = float(input_clip)

    def normalize(self, image: torch.Tensor) -> torch.Tensor:
        """Encoder input. ``dataset``: fixed (ImageNet) mean/std. ``per_image``: each image's own
        channel means and one contrast scale, clipped at +-input_clip: fog (a blend towards the
        airlight) and night (a dark exposure) then reach the encoder with the contrast of a clear
        day, which a fixed normalisation cannot give them; the bright lamps of a night frame are
        clipped instead of dominating the scale."""
        if self.input_norm == "dataset":
            return (image - self.mean) / self.std
        centred = image - image.mean(dim=(2, 3), keepdim=True)
        scale = centred.square().mean(dim=(1, 2, 3), keepdim=True).sqrt().clamp_min(1e-3)
        return (centred / scale).clamp(-self.input_clip, self.input_clip)

    def forward(self, image: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        e1, e2, e3 = self.encoder(self.normalize(image))
        pyramid, x = [], e3
        for block, skip, proj, conf in zip(self.decoder, (e2, e1, None), self.projections, self.confidences):
            x = block(x, skip)
            pyramid.append((F.normalize(proj(x), dim=1), torch.sigmoid(conf(x))))
        return pyramid

    def example_inputs(self, batch_size: int = 1) -> tuple[torch.Tensor]:
        return (torch.zeros(batch_size, 3, *self.export_size),)

    # --- export protocol ---
    def export_module(self) -> nn.Module:
        from timm.utils import reparameterize_model

        return PyramidExport(reparameterize_model(self.eval())).eval()

    def export_spec(self) -> ExportSpec:
        outputs = []
        for level, stride in enumerate((4, 2, 1)):
            h, w = f"height/{stride}", f"width/{stride}"
            outputs.append(
                TensorSpec(
                    f"features{level}",
                    ["batch", self.feature_dim, h, w],
                    "float32",
                    None,
                    f"unit features, 1/{stride}",
                )
            )
            outputs.append(
                TensorSpec(
                    f"confidence{level}", ["batch", 1, h, w], "float32", (0.0, 1.0), f"confidence, 1/{stride}"
                )
            )
        return ExportSpec(
            family=FAMILY,
            inputs=[
                TensorSpec(
                    "image",
                    ["batch", 3, "height", "width"],
                    "float32",
                    (0.0, 1.0),
                    "RGB, H and W multiples of 8",
                )
            ],
            outputs=outputs,
            atol=2e-4,
            rtol=1e-3,
            dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"}},
            axis_multiples={"height": 8, "width": 8},
            preprocessing={
                "levels": [4, 2, 1],
                "input_multiple": 8,
                "mean_std_inside": True,
                "input_norm": self.input_norm,
                "encoder": self.encoder_name,
            },
        )

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor]:
        return (torch.rand(batch_size, 3, *self.export_size, generator=generator),)

    def parity_inputs(self, generator: torch.Generator) -> tuple[torch.Tensor]:
        """Another batch size and image size than at trace time: proves both are dynamic."""
        h, w = self.export_size
        return (torch.rand(1, 3, h + 64, w - 32, generator=generator),)
