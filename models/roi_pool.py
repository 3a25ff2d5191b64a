"""Multi-scale RoIAlign whose exported graph merges the pyramid levels with one Gather.

torchvision's ``MultiScaleRoIAlign`` merges the per-level results in a traced graph with one
``ScatterElements`` per level, each over an index expanded to the full ``[N, C, S, S]`` output
(``torchvision.ops.poolers._onnx_merge_levels``). In onnxruntime on the CPU that scatter and its
Expand cost more than the RoIAlign itself (a Mask R-CNN-lite box pooler at 200 proposals: 12 ms of
scatter against 10 ms of RoIAlign, ``benchmarks/maskrcnn_profile.py``). Concatenating the levels'
results and gathering rows by the inverse permutation gives the same tensor with one row copy. The
eager path (training, evaluation in PyTorch) is torchvision's, untouched; the module holds no
parameters, so checkpoints of either class load into the other.
"""

from __future__ import annotations

import torch
import torchvision
from torch import Tensor
from torchvision.ops import MultiScaleRoIAlign, roi_align
from torchvision.ops.poolers import _convert_to_roi_format, _filter_input, _setup_scales

__all__ = ["GatherMergeRoIAlign"]


class GatherMergeRoIAlign(MultiScaleRoIAlign):
    """``MultiScaleRoIAlign`` with a Gather-based level merge when traced for ONNX export."""

    def forward(
        self, x: dict[str, Tensor], boxes: list[Tensor], image_shapes: list[tuple[int, int]]
    ) -> Tensor:
        if not torchvision._is_tracing():
            return super().forward(x, boxes, image_shapes)
        features = _filter_input(x, self.featmap_names)
        if self.scales is None or self.map_levels is None:
            self.scales, self.map_levels = _setup_scales(
                features, image_shapes, self.canonical_scale, self.canonical_level
            )
        rois = _convert_to_roi_format(boxes)
        if len(features) == 1:
            return roi_align(features[0], rois, self.output_size, self.scales[0], self.sampling_ratio)
        levels = self.map_levels(boxes)
        pooled, order = [], []
        for level, (feature, scale) in enumerate(zip(features, self.scales)):
            index = torch.where(levels == level)[0]
            pooled.append(roi_align(feature, rois[index], self.output_size, scale, self.sampling_ratio))
            order.append(index)
        # row i of the concatenation is RoI order[i]: gather it back into the RoIs' order
        return torch.cat(pooled)[torch.argsort(torch.cat(order))]
