"""YOLO-style small-target detector (YOLOv8 family shape; papers/001): C2f/SPPF backbone, PAN-FPN neck,
anchor-free decoupled DFL head on P3-P5, and optionally an extra stride-4 P2 level for tiny targets.

``scale`` picks YOLOv8's (depth, width, max channels) multipliers (n/s/m); ``p2=True`` adds the
stride-4 branch of ``yolov8-p2.yaml`` (upsample P3 once more, fuse with the stride-4 backbone map,
then re-descend). ``forward`` returns the raw per-level head maps the loss needs; ``predict`` decodes
them to boxes (xyxy, input pixels) and class probabilities, which is also the exported graph.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from models.export_api import ExportSpec
from models.registry import register_model
from models.yolo_blocks import SPPF, C2f, Conv, DetectHead, dist2bbox, make_anchors
from uavloc.model_metadata import TensorSpec

FAMILY = "yolo"

# YOLOv8 scales: depth multiple, width multiple, max channels.
SCALES = {
    "n": (0.33, 0.25, 1024),
    "s": (0.33, 0.50, 1024),
    "m": (0.67, 0.75, 768),
    "l": (1.00, 1.00, 512),
}


class _Export(nn.Module):
    def __init__(self, net: YoloDetector):
        super().__init__()
        self.net = net

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net.predict(self.net(images))


@register_model("yolo")
class YoloDetector(nn.Module):
    """Backbone + PAN-FPN + decoupled DFL head; ``forward(images) -> list of [B, 4*reg_max+nc, H_l, W_l]``."""

    family = FAMILY

    def __init__(
        self,
        n_classes: int,
        class_names: Sequence[str] | None = None,
        scale: str = "n",
        depth_multiple: float | None = None,
        width_multiple: float | None = None,
        max_channels: int | None = None,
        p2: bool = False,
        reg_max: int = 16,
        image_size: int = 640,
        bn_momentum: float = 0.03,
    ):
        super().__init__()
        if n_classes is None or int(n_classes) < 1:
            raise ValueError(f"n_classes must be >= 1, got {n_classes}")
        if scale not in SCALES:
            raise ValueError(f"scale={scale!r}: choose one of {', '.join(SCALES)}")
        d, w, mc = SCALES[scale]
        d = float(depth_multiple or d)
        w = float(width_multiple or w)
        mc = int(max_channels or mc)
        self.n_classes = int(n_classes)
        self.class_names = list(class_names) if class_names else [str(i) for i in range(self.n_classes)]
        if len(self.class_names) != self.n_classes:
            raise ValueError(f"{len(self.class_names)} class names for n_classes={self.n_classes}")
        self.reg_max = int(reg_max)
        self.p2 = bool(p2)
        self.image_size = int(image_size)
        if self.image_size % 32:
            raise ValueError(f"image_size={image_size}: must be a multiple of 32 (the deepest stride)")

        def ch(c: int) -> int:  # width multiple, rounded to a multiple of 8 (YOLOv8's make_divisible)
            return max(8, int(-(-min(c, mc) * w // 8) * 8))

        def rep(n: int) -> int:
            return max(round(n * d), 1) if n > 1 else n

        c1, c2, c3, c4, c5 = ch(64), ch(128), ch(256), ch(512), ch(1024)
        self.stem = Conv(3, c1, 3, 2)  # P1/2
        self.stage2 = nn.Sequential(Conv(c1, c2, 3, 2), C2f(c2, c2, rep(3), True))  # P2/4
        self.stage3 = nn.Sequential(Conv(c2, c3, 3, 2), C2f(c3, c3, rep(6), True))  # P3/8
        self.stage4 = nn.Sequential(Conv(c3, c4, 3, 2), C2f(c4, c4, rep(6), True))  # P4/16
        self.stage5 = nn.Sequential(Conv(c4, c5, 3, 2), C2f(c5, c5, rep(3), True), SPPF(c5, c5, 5))  # P5/32
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        # Top-down (FPN).
        self.td4 = C2f(c5 + c4, c4, rep(3))
        self.td3 = C2f(c4 + c3, c3, rep(3))
        if self.p2:
            self.td2 = C2f(c3 + c2, c2, rep(3))
            self.down2 = Conv(c2, c2, 3, 2)
            self.bu3 = C2f(c2 + c3, c3, rep(3))
        # Bottom-up (PAN).
        self.down3 = Conv(c3, c3, 3, 2)
        self.bu4 = C2f(c3 + c4, c4, rep(3))
        self.down4 = Conv(c4, c4, 3, 2)
        self.bu5 = C2f(c4 + c5, c5, rep(3))
        self.strides = (4, 8, 16, 32) if self.p2 else (8, 16, 32)
        channels = (c2, c3, c4, c5) if self.p2 else (c3, c4, c5)
        self.head = DetectHead(self.n_classes, channels, self.strides, self.reg_max)
        self.head.init_bias(self.image_size)
        # YOLOv8 uses 0.03; short schedules want more (running statistics lag fast-moving weights,
        # and eval-mode outputs are then far from train-mode ones).
        for module in self.modules():
            if isinstance(module, nn.BatchNorm2d):
                module.momentum = float(bn_momentum)

    @property
    def stride(self) -> int:
        return max(self.strides)

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        x2 = self.stage2(self.stem(images))
        x3 = self.stage3(x2)
        x4 = self.stage4(x3)
        x5 = self.stage5(x4)
        t4 = self.td4(torch.cat([self.up(x5), x4], 1))
        t3 = self.td3(torch.cat([self.up(t4), x3], 1))
        outs = []
        if self.p2:
            p2 = self.td2(torch.cat([self.up(t3), x2], 1))
            t3 = self.bu3(torch.cat([self.down2(p2), t3], 1))
            outs.append(p2)
        p4 = self.bu4(torch.cat([self.down3(t3), t4], 1))
        p5 = self.bu5(torch.cat([self.down4(p4), x5], 1))
        outs += [t3, p4, p5]
        return self.head(outs)

    def split(
        self, maps: list[torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Flatten head maps: box bins [B,A,4*reg_max], class logits [B,A,nc], anchors [A,2], strides [A,1]."""
        b = maps[0].shape[0]
        flat = torch.cat([m.flatten(2) for m in maps], 2)  # [B, no, A]
        box, cls = flat.split((4 * self.reg_max, self.n_classes), 1)
        anchors, strides = make_anchors([m.shape[2:] for m in maps], self.strides, flat.device, flat.dtype)
        return box.permute(0, 2, 1).reshape(b, -1, 4 * self.reg_max), cls.permute(0, 2, 1), anchors, strides

    def predict(self, maps: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoded boxes [B,A,4] (xyxy, input pixels) and class probabilities [B,A,nc]."""
        box, cls, anchors, strides = self.split(maps)
        dist = self.head.dfl(box.permute(0, 2, 1)).permute(0, 2, 1)  # [B,A,4]
        boxes = dist2bbox(dist, anchors.unsqueeze(0)) * strides.unsqueeze(0)
        return boxes, cls.sigmoid()

    def example_inputs(self, batch_size: int = 1) -> tuple[torch.Tensor]:
        return (torch.zeros(batch_size, 3, self.image_size, self.image_size),)

    # --- export protocol (models.export_api.ExportableModel) ---
    def export_module(self) -> nn.Module:
        return _Export(self).eval()

    def export_spec(self) -> ExportSpec:
        return ExportSpec(
            family=FAMILY,
            inputs=[
                TensorSpec(
                    "images",
                    ["batch", 3, "height", "width"],
                    "float32",
                    (0.0, 1.0),
                    "RGB in [0,1], letterboxed (grey 114), sides multiples of the stride",
                )  # fmt: skip
            ],
            outputs=[
                TensorSpec("boxes", ["batch", "anchors", 4], "float32", None, "xyxy, input pixels"),
                TensorSpec(
                    "scores", ["batch", "anchors", self.n_classes], "float32", None, "class probabilities"
                ),
            ],
            dynamic_axes={"images": {0: "batch", 2: "height", 3: "width"}},
            axis_multiples={"height": self.stride, "width": self.stride},
            atol=2e-3,
            rtol=1e-3,
            class_names=list(self.class_names),
            normalization={"scale": 1.0 / 255.0, "mean": [0.0, 0.0, 0.0], "std": [1.0, 1.0, 1.0]},
            preprocessing={
                "image_size": self.image_size,
                "stride": self.stride,
                "strides": list(self.strides),
                "pad_value": 114,
                "letterbox": True,
                "color": "RGB",
                "nms": "numpy (uavloc.detect.decode)",
            },
        )

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor]:
        s = self.image_size
        return (torch.rand(batch_size, 3, s, s, generator=generator),)

    def parity_inputs(self, generator: torch.Generator) -> tuple[torch.Tensor]:
        # Another batch and a non-square size: catches a batch or side baked in at trace time.
        s = self.image_size
        return (torch.rand(3, 3, s, s + self.stride, generator=generator),)
