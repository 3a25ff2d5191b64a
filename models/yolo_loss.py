"""YOLOv8 detection loss: BCE on task-aligned soft class targets, CIoU + DFL on the positive anchors.

``loss = (box_gain * L_ciou + cls_gain * L_bce + dfl_gain * L_dfl) * batch_size`` as in Ultralytics
(so its published hyper-parameters carry over); every term is normalised by the sum of the soft
class targets. Targets arrive as one [N,6] tensor of ``(image index, class, x1, y1, x2, y2)`` in
input pixels. ``nwd_ratio > 0`` blends the box term towards the normalised Wasserstein distance
(``(1 - r) (1 - CIoU) + r (1 - NWD)``, as in the tiny-object detection literature), which does not
saturate at zero overlap and scales with the target's size in pixels, not with its stride.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from models.yolo_assign import TaskAlignedAssigner, bbox_iou, normalized_wasserstein
from models.yolo_blocks import bbox2dist, dist2bbox


def dfl_loss(pred_dist: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Distribution focal loss [N,1]: cross-entropy to the two bins around each target distance."""
    reg_max = pred_dist.shape[-1]
    left = target.long()
    right = (left + 1).clamp(max=reg_max - 1)
    wl = right.float() - target
    wr = 1 - wl
    loss = (
        F.cross_entropy(pred_dist.reshape(-1, reg_max), left.view(-1), reduction="none").view(left.shape) * wl
    )
    loss = (
        loss
        + F.cross_entropy(pred_dist.reshape(-1, reg_max), right.view(-1), reduction="none").view(left.shape)
        * wr
    )
    return loss.mean(-1, keepdim=True)


class YoloLoss(nn.Module):
    """Callable ``loss(net, maps, targets) -> (total, parts)``; gains and assigner settings from config."""

    def __init__(
        self,
        box_gain: float = 7.5,
        cls_gain: float = 0.5,
        dfl_gain: float = 1.5,
        topk: int = 10,
        alpha: float = 0.5,
        beta: float = 6.0,
        center_radius: float = 0.0,
        center_radius_stride: str = "finest",
        nwd_ratio: float = 0.0,
        nwd_constant: float = 12.8,
    ):
        super().__init__()
        if not 0.0 <= float(nwd_ratio) <= 1.0 or float(nwd_constant) <= 0:
            raise ValueError(
                f"loss.nwd_ratio must be in [0, 1] and loss.nwd_constant > 0 (pixels), got {nwd_ratio}, {nwd_constant}"
            )
        self.box_gain, self.cls_gain, self.dfl_gain = float(box_gain), float(cls_gain), float(dfl_gain)
        self.nwd_ratio, self.nwd_constant = float(nwd_ratio), float(nwd_constant)
        self.assigner = TaskAlignedAssigner(topk, alpha, beta, center_radius, center_radius_stride)

    @staticmethod
    def pad_targets(
        targets: torch.Tensor, batch_size: int
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """[N,6] -> labels [B,M,1], boxes [B,M,4], mask [B,M,1] padded to the most boxes per image."""
        device = targets.device
        if targets.numel() == 0:
            z = torch.zeros(batch_size, 0, 1, device=device)
            return z.long(), torch.zeros(batch_size, 0, 4, device=device), z.bool()
        idx = targets[:, 0].long()
        counts = torch.bincount(idx, minlength=batch_size)
        m = int(counts.max())
        order = torch.argsort(idx, stable=True)
        idx_sorted = idx[order]
        starts = torch.cumsum(counts, 0) - counts
        slot = torch.arange(len(idx), device=device) - starts[idx_sorted]
        labels = torch.zeros(batch_size, m, 1, device=device, dtype=torch.long)
        boxes = torch.zeros(batch_size, m, 4, device=device, dtype=targets.dtype)
        mask = torch.zeros(batch_size, m, 1, device=device, dtype=torch.bool)
        labels[idx_sorted, slot, 0] = targets[order, 1].long()
        boxes[idx_sorted, slot] = targets[order, 2:6]
        mask[idx_sorted, slot, 0] = True
        return labels, boxes, mask

    def forward(
        self, net: nn.Module, maps: list[torch.Tensor], targets: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        box_bins, cls_logits, anchors, strides = net.split(maps)
        b, a, _ = cls_logits.shape
        reg_max = net.reg_max
        box_bins, cls_logits = box_bins.float(), cls_logits.float()
        anchors, strides = anchors.float(), strides.float()
        # Decode predicted boxes in feature units of each anchor's level.
        prob = box_bins.view(b, a, 4, reg_max).softmax(3)
        dist = (prob * torch.arange(reg_max, device=prob.device, dtype=prob.dtype)).sum(3)
        pred_boxes = dist2bbox(dist, anchors.unsqueeze(0))  # [B,A,4] feature units
        labels, gt_boxes, mask_gt = self.pad_targets(targets.float(), b)
        _, target_boxes, target_scores, fg, _ = self.assigner(
            cls_logits.detach().sigmoid(),
            (pred_boxes.detach() * strides).to(gt_boxes.dtype),
            anchors * strides,
            strides,
            labels,
            gt_boxes,
            mask_gt,
        )
        score_sum = target_scores.sum().clamp(min=1.0)
        loss_cls = (
            F.binary_cross_entropy_with_logits(cls_logits, target_scores, reduction="none").sum() / score_sum
        )
        if fg.any():
            weight = target_scores.sum(-1)[fg].unsqueeze(-1)  # [P,1]
            tb = target_boxes / strides.unsqueeze(0)  # feature units
            box_error = 1.0 - bbox_iou(pred_boxes[fg], tb[fg], ciou=True)
            if self.nwd_ratio > 0:
                nwd = normalized_wasserstein((pred_boxes * strides)[fg], target_boxes[fg], self.nwd_constant)
                box_error = (1.0 - self.nwd_ratio) * box_error + self.nwd_ratio * (1.0 - nwd)
            loss_box = (box_error.unsqueeze(-1) * weight).sum() / score_sum
            target_ltrb = bbox2dist(anchors.unsqueeze(0).expand(b, -1, -1), tb, reg_max - 1)
            loss_dfl = (
                dfl_loss(box_bins.view(b, a, 4, reg_max)[fg], target_ltrb[fg]) * weight
            ).sum() / score_sum
        else:
            loss_box = loss_dfl = box_bins.sum() * 0.0
        parts = {
            "loss_box": loss_box.detach(),
            "loss_cls": loss_cls.detach(),
            "loss_dfl": loss_dfl.detach(),
            "positives": fg.sum().float(),
        }
        total = (self.box_gain * loss_box + self.cls_gain * loss_cls + self.dfl_gain * loss_dfl) * b
        return total, parts
