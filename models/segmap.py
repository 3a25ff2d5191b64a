"""SegMap 3D segment descriptor: voxel CNN encoder, 64-d descriptor, identity classifier, decoder.

Follows the segmappy CNN (papers/002 section 3.6): three 3x3x3 Conv3D + ReLU with two 2x max
pools, flatten, the segment's metric extent ("scales") concatenated, dense 512 -> BN -> dropout,
dense 64 + ReLU = descriptor; a BN -> dropout -> linear head over segment identities; and a dense +
transposed-conv decoder that reconstructs the occupancy grid from the descriptor. The decoder
returns logits (not probabilities) so the weighted BCE is computed stably.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from models.export_api import ExportSpec
from models.registry import register_model
from uavloc.model_metadata import TensorSpec
from uavloc.segments.preprocess import CENTERS

FAMILY = "segmap"


def _conv_block(c_in: int, c_out: int, batchnorm: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Conv3d(c_in, c_out, kernel_size=3, padding=1, bias=not batchnorm)]
    if batchnorm:
        layers.append(nn.BatchNorm3d(c_out))
    layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class SegMapDescriptorHead(nn.Module):
    """The exported part: (voxels, scales) -> L2-ready descriptor."""

    def __init__(self, net: SegMapNet):
        super().__init__()
        self.net = net

    def forward(self, voxels: torch.Tensor, scales: torch.Tensor) -> torch.Tensor:
        return self.net.describe(voxels, scales)


@register_model("segmap_cnn")
class SegMapNet(nn.Module):
    """Voxel autoencoder + classifier; ``forward`` returns descriptor, class logits and reconstruction logits."""

    family = FAMILY

    def __init__(
        self,
        n_classes: int,
        voxels: Sequence[int] = (32, 32, 16),
        conv_channels: Sequence[int] = (32, 64, 64),
        dense_units: int = 512,
        descriptor_dim: int = 64,
        dropout: float = 0.5,
        descriptor_dropout: float = 0.35,
        conv_batchnorm: bool = False,
        decoder_channels: int = 32,
        max_scale_m: float = 1000.0,
        align: bool = True,
        center: str = "mean",
        min_extent_m: float = 0.1,
        channels_last: bool = True,
    ):
        super().__init__()
        if n_classes is None or int(n_classes) < 2:
            raise ValueError(f"n_classes must be >= 2 segment identities, got {n_classes}")
        self.voxels = tuple(int(v) for v in voxels)
        if len(self.voxels) != 3 or any(v % 4 for v in self.voxels):
            raise ValueError(f"voxels must be 3 sizes divisible by 4 (two 2x pools), got {list(voxels)}")
        if center not in CENTERS:
            raise ValueError(f"center={center!r}: choose one of {', '.join(CENTERS)}")
        if len(conv_channels) != 3:
            raise ValueError(f"conv_channels must list 3 channel counts, got {list(conv_channels)}")
        self.n_classes = int(n_classes)
        self.descriptor_dim = int(descriptor_dim)
        self.max_scale_m = float(max_scale_m)
        # How segments must be turned into grids for this network (like timm's pretrained_cfg);
        # the data config reads these, and the export carries them to the runtime.
        self.input_config = {
            "voxels": list(self.voxels),
            "align": "pca_z" if align else "none",
            "scale": "fit",
            "center": str(center),
            "min_extent_m": float(min_extent_m),
        }
        c1, c2, c3 = (int(c) for c in conv_channels)
        self.encoder = nn.Sequential(
            _conv_block(1, c1, conv_batchnorm),
            nn.MaxPool3d(2),
            _conv_block(c1, c2, conv_batchnorm),
            nn.MaxPool3d(2),
            _conv_block(c2, c3, conv_batchnorm),
        )
        self.bottleneck = tuple(v // 4 for v in self.voxels)
        flat = c3 * self.bottleneck[0] * self.bottleneck[1] * self.bottleneck[2]
        self.dense = nn.Sequential(
            nn.Linear(flat + 3, dense_units),
            nn.ReLU(inplace=True),
            nn.BatchNorm1d(dense_units),
            nn.Dropout(dropout),
        )
        self.descriptor = nn.Sequential(nn.Linear(dense_units, descriptor_dim), nn.ReLU(inplace=True))
        self.classifier = nn.Sequential(
            nn.BatchNorm1d(descriptor_dim),
            nn.Dropout(descriptor_dropout),
            nn.Linear(descriptor_dim, n_classes),
        )
        self.decoder_channels = int(decoder_channels)
        self.decoder_dense = nn.Sequential(
            nn.Linear(
                descriptor_dim,
                decoder_channels * self.bottleneck[0] * self.bottleneck[1] * self.bottleneck[2],
            ),
            nn.ReLU(inplace=True),
        )
        up = dict(kernel_size=3, stride=2, padding=1, output_padding=1, bias=False)
        self.decoder = nn.Sequential(
            nn.ConvTranspose3d(decoder_channels, decoder_channels, **up),
            nn.ReLU(inplace=True),
            nn.ConvTranspose3d(decoder_channels, decoder_channels, **up),
            nn.ReLU(inplace=True),
            nn.Conv3d(decoder_channels, 1, kernel_size=3, padding=1, bias=False),
        )
        self._init_weights()
        # channels-last 3D is ~1.5x faster for these convolutions on oneDNN (CPU) and cuDNN.
        self.memory_format = torch.channels_last_3d if channels_last else torch.contiguous_format
        self.to(memory_format=self.memory_format)

    def _init_weights(self) -> None:
        # Xavier as segmappy; keeps the ReLU stack from dying at the start.
        for module in self.modules():
            if isinstance(module, (nn.Conv3d, nn.ConvTranspose3d, nn.Linear)):
                nn.init.xavier_uniform_(module.weight)
                if module.bias is not None:
                    nn.init.zeros_(module.bias)

    def _to_memory_format(self, x: torch.Tensor) -> torch.Tensor:
        # A layout hint only; ONNX has no memory formats (and the TorchScript exporter rejects them).
        if torch.onnx.is_in_onnx_export():
            return x
        return x.contiguous(memory_format=self.memory_format)

    def describe(self, voxels: torch.Tensor, scales: torch.Tensor) -> torch.Tensor:
        """Descriptor of each segment: voxels [B,1,X,Y,Z] in {0,1}, scales [B,3] metric extent in m."""
        features = self.encoder(self._to_memory_format(voxels)).flatten(1)
        features = torch.cat([features, scales.to(features.dtype)], dim=1)
        return self.descriptor(self.dense(features))

    def decode(self, descriptor: torch.Tensor) -> torch.Tensor:
        """Occupancy logits [B,1,X,Y,Z] reconstructed from the descriptor."""
        grid = self.decoder_dense(descriptor).view(-1, self.decoder_channels, *self.bottleneck)
        return self.decoder(self._to_memory_format(grid))

    def forward(self, voxels: torch.Tensor, scales: torch.Tensor) -> dict[str, torch.Tensor]:
        descriptor = self.describe(voxels, scales)
        return {
            "descriptor": descriptor,
            "logits": self.classifier(descriptor),
            "reconstruction_logits": self.decode(descriptor),
        }

    def example_inputs(self, batch_size: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
        """Zero inputs of the right shape (Lightning's ``example_input_array``)."""
        return torch.zeros(batch_size, 1, *self.voxels), torch.ones(batch_size, 3)

    # --- export protocol (models.export_api.ExportableModel) ---
    def export_module(self) -> nn.Module:
        return SegMapDescriptorHead(self).eval()

    def export_spec(self) -> ExportSpec:
        x, y, z = self.voxels
        return ExportSpec(
            family=FAMILY,
            inputs=[
                TensorSpec(
                    "voxels", ["batch", 1, x, y, z], "float32", (0.0, 1.0), "occupancy grid, PCA-aligned"
                ),
                TensorSpec(
                    "scales", ["batch", 3], "float32", (0.0, self.max_scale_m), "segment extent x,y,z in m"
                ),
            ],
            outputs=[
                TensorSpec("descriptor", ["batch", self.descriptor_dim], "float32", None, "L2 descriptor")
            ],
            atol=1e-4,
            rtol=1e-3,
            preprocessing=dict(self.input_config),
        )

    def random_export_inputs(
        self, batch_size: int, generator: torch.Generator
    ) -> tuple[torch.Tensor, torch.Tensor]:
        voxels = (torch.rand(batch_size, 1, *self.voxels, generator=generator) < 0.08).float()
        scales = 0.2 + 9.8 * torch.rand(batch_size, 3, generator=generator)
        return voxels, scales
