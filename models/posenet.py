"""PoseNet baseline (Kendall et al., the CNN baseline of papers/004 Tables 3-4) in LandNet's framework.

A torchvision ResNet (``weights=None``: nothing is downloaded) with its classifier removed, global
average pooling, and LandNet's two MLP heads; same inputs, outputs, position normalisation, loss and
export as `models.landnet.LandNet`, so the two are compared on equal terms.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torchvision
from torch import nn

from models.landnet import PoseRegressorMixin, mlp_head
from models.registry import register_model

BACKBONES = ("resnet18", "resnet34", "resnet50")


@register_model("posenet")
class PoseNet(PoseRegressorMixin, nn.Module):
    """ResNet + MLP pose regressor; ``forward(image)`` -> ``{"position", "quaternion"}`` as LandNet."""

    def __init__(
        self,
        image_size: Sequence[int] = (224, 224),
        backbone: str = "resnet34",
        head_hidden: int = 1024,
        head_activation: str = "relu",
        dropout: float = 0.1,
        position_mean: Sequence[float] | None = None,
        position_std: Sequence[float] | None = None,
        runway: dict | None = None,
    ):
        super().__init__()
        if backbone not in BACKBONES:
            raise ValueError(f"backbone {backbone!r}: choose one of {', '.join(BACKBONES)}")
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.architecture = {"name": "posenet", "backbone": backbone, "image_size": list(self.image_size)}
        self.runway = dict(runway or {})
        resnet = getattr(torchvision.models, backbone)(weights=None)
        features = resnet.fc.in_features
        resnet.fc = nn.Identity()
        self.backbone = resnet
        self.position_head = mlp_head(features, head_hidden, 3, dropout, head_activation)
        self.orientation_head = mlp_head(features, head_hidden, 4, dropout, head_activation)
        with torch.no_grad():
            self.orientation_head[-1].bias.copy_(torch.tensor([1.0, 0.0, 0.0, 0.0]))
        self._init_pose_buffers(position_mean, position_std)

    def forward(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.backbone(image)
        return self._outputs(self.position_head(f), self.orientation_head(f))
