"""Task-aligned assignment (TOOD / YOLOv8's TaskAlignedAssigner) and box similarities (IoU, CIoU, NWD).

For every ground-truth box, candidate anchors are those whose centres fall inside it (or, with
``center_radius > 0``, within that many strides of its centre: tiny targets of 2-6 px otherwise
often contain no anchor centre at all). The radius is in the finest level's stride at every level
(``center_radius_stride="finest"``, the default) or in each anchor's own level's (``"own"``). With
its own stride a coarse level's anchors up to 32 px away become candidates of an 8 px box, whose
distances its DFL bins (one stride each) resolve poorly; on the real Halmstad clips "finest" scored
higher on targets under 32 px (docs/detector.md). Each candidate scores
``t = s^alpha * IoU^beta`` (s = the predicted probability of the box's class); the ``topk`` best
become positives, an anchor claimed by several boxes keeps the one it overlaps most, and soft
targets are ``t`` normalised so that each box's best anchor gets that box's best IoU.
"""

from __future__ import annotations

import math

import torch


def bbox_iou(box1: torch.Tensor, box2: torch.Tensor, ciou: bool = False, eps: float = 1e-7) -> torch.Tensor:
    """IoU (or Complete-IoU) of xyxy boxes broadcast over leading dims; returns [...]."""
    b1x1, b1y1, b1x2, b1y2 = box1.unbind(-1)
    b2x1, b2y1, b2x2, b2y2 = box2.unbind(-1)
    w1, h1 = b1x2 - b1x1, (b1y2 - b1y1).clamp(min=eps)
    w2, h2 = b2x2 - b2x1, (b2y2 - b2y1).clamp(min=eps)
    inter = (torch.minimum(b1x2, b2x2) - torch.maximum(b1x1, b2x1)).clamp(0) * (
        torch.minimum(b1y2, b2y2) - torch.maximum(b1y1, b2y1)
    ).clamp(0)
    union = w1 * h1 + w2 * h2 - inter + eps
    iou = inter / union
    if not ciou:
        return iou
    cw = torch.maximum(b1x2, b2x2) - torch.minimum(b1x1, b2x1)
    chh = torch.maximum(b1y2, b2y2) - torch.minimum(b1y1, b2y1)
    c2 = cw**2 + chh**2 + eps
    rho2 = ((b2x1 + b2x2 - b1x1 - b1x2) ** 2 + (b2y1 + b2y2 - b1y1 - b1y2) ** 2) / 4
    v = (4 / math.pi**2) * (torch.atan(w2 / h2) - torch.atan(w1 / h1)).pow(2)
    with torch.no_grad():
        alpha = v / (v - iou + (1 + eps))
    return iou - (rho2 / c2 + v * alpha)


def normalized_wasserstein(box1: torch.Tensor, box2: torch.Tensor, constant: float) -> torch.Tensor:
    """Normalised Gaussian Wasserstein distance (Wang et al. 2021) of xyxy pixel boxes, in (0, 1].

    Each box is the 2D Gaussian N(centre, diag(w^2, h^2) / 4); ``exp(-W2 / constant)`` with W2 the
    2-Wasserstein distance in pixels. Unlike IoU it falls smoothly with a one-pixel shift of an 8 px
    box (IoU drops from 1 to ~0.78 there, and to 0 when the boxes no longer touch), which is why it
    helps targets of a few pixels. ``constant`` is a length in pixels, about the targets' mean size.
    """
    c1, c2 = (box1[..., :2] + box1[..., 2:]) / 2, (box2[..., :2] + box2[..., 2:]) / 2
    wh1, wh2 = box1[..., 2:] - box1[..., :2], box2[..., 2:] - box2[..., :2]
    w2 = ((c1 - c2) ** 2).sum(-1) + (((wh1 - wh2) / 2) ** 2).sum(-1)
    return torch.exp(-torch.sqrt(w2 + 1e-12) / constant)


class TaskAlignedAssigner(torch.nn.Module):
    """Assign ground truth to anchors by the task-aligned metric; see the module docstring."""

    def __init__(
        self,
        topk: int = 10,
        alpha: float = 0.5,
        beta: float = 6.0,
        center_radius: float = 0.0,
        center_radius_stride: str = "finest",
        eps: float = 1e-9,
    ):
        super().__init__()
        if center_radius_stride not in ("own", "finest"):
            raise ValueError(f"center_radius_stride must be 'own' or 'finest', got {center_radius_stride!r}")
        self.topk, self.alpha, self.beta = int(topk), float(alpha), float(beta)
        self.center_radius, self.eps = float(center_radius), float(eps)
        self.center_radius_stride = center_radius_stride

    @torch.no_grad()
    def forward(
        self,
        pd_scores: torch.Tensor,  # [B,A,C] probabilities
        pd_bboxes: torch.Tensor,  # [B,A,4] xyxy pixels
        anc_points: torch.Tensor,  # [A,2] pixels
        anc_strides: torch.Tensor,  # [A,1]
        gt_labels: torch.Tensor,  # [B,M,1] long
        gt_bboxes: torch.Tensor,  # [B,M,4] xyxy pixels
        mask_gt: torch.Tensor,  # [B,M,1] bool/float: real (not padding) boxes
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Returns target labels [B,A], boxes [B,A,4], scores [B,A,C], foreground mask [B,A], gt index [B,A]."""
        b, a, c = pd_scores.shape
        m = gt_bboxes.shape[1]
        device = pd_scores.device
        if m == 0:
            return (
                torch.zeros(b, a, dtype=torch.long, device=device),
                torch.zeros(b, a, 4, device=device, dtype=pd_bboxes.dtype),
                torch.zeros_like(pd_scores),
                torch.zeros(b, a, dtype=torch.bool, device=device),
                torch.zeros(b, a, dtype=torch.long, device=device),
            )
        mask_gt = mask_gt.to(pd_scores.dtype)
        in_gts = self._candidates(anc_points, anc_strides, gt_bboxes)  # [B,M,A]
        mask = in_gts * mask_gt
        # Alignment metric of every (gt, anchor) candidate pair.
        labels = gt_labels.long().squeeze(-1).clamp(0, c - 1)  # [B,M]
        scores = pd_scores.permute(0, 2, 1).gather(1, labels.unsqueeze(-1).expand(b, m, a))  # [B,M,A]
        overlaps = bbox_iou(gt_bboxes.unsqueeze(2), pd_bboxes.unsqueeze(1), ciou=True).clamp_(0)
        overlaps = overlaps * (mask > 0)
        scores = scores * (mask > 0)
        align = scores.pow(self.alpha) * overlaps.pow(self.beta)
        # Top-k anchors per gt among its candidates.
        k = min(self.topk, a)
        top_idx = align.topk(k, dim=-1).indices  # [B,M,k]
        mask_topk = torch.zeros_like(align).scatter_(-1, top_idx, 1.0)
        mask_pos = mask_topk * mask
        # An anchor claimed by several gts keeps the gt it overlaps most.
        fg = mask_pos.sum(1)  # [B,A]
        if (fg > 1).any():
            multi = (fg.unsqueeze(1) > 1).expand(-1, m, -1)
            best = overlaps.argmax(1)
            is_best = torch.zeros_like(mask_pos).scatter_(1, best.unsqueeze(1), 1.0)
            mask_pos = torch.where(multi, is_best, mask_pos)
            fg = mask_pos.sum(1)
        gt_idx = mask_pos.argmax(1)  # [B,A]
        fg_mask = fg > 0
        batch = torch.arange(b, device=device).unsqueeze(-1)
        target_labels = labels[batch, gt_idx]  # [B,A]
        target_bboxes = gt_bboxes[batch, gt_idx]  # [B,A,4]
        target_scores = torch.nn.functional.one_hot(target_labels, c).to(pd_scores.dtype)
        target_scores = target_scores * fg_mask.unsqueeze(-1)
        # Normalise: each gt's best anchor gets that gt's best IoU.
        align = align * mask_pos
        pos_align = align.amax(-1, keepdim=True)
        pos_overlap = (overlaps * mask_pos).amax(-1, keepdim=True)
        # A tiny eps here (not 1e-9): for boxes of a few pixels IoU^6 at the start of training is ~1e-13,
        # and a 1e-9 floor would scale their soft targets (and the box/DFL loss weights) to ~0.
        norm = (align * pos_overlap / (pos_align + 1e-30)).amax(1).unsqueeze(-1)  # [B,A,1]
        return target_labels, target_bboxes, target_scores * norm, fg_mask, gt_idx

    def _candidates(self, points: torch.Tensor, strides: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
        """[B,M,A] 1 where the anchor centre lies inside the gt box (grown to ``center_radius`` strides)."""
        x1y1, x2y2 = gt.unsqueeze(2).chunk(2, -1)  # [B,M,1,2]
        if self.center_radius > 0:
            centre = (x1y1 + x2y2) / 2
            unit = strides.amin() if self.center_radius_stride == "finest" else strides.view(1, 1, -1, 1)
            r = self.center_radius * unit
            x1y1 = torch.minimum(x1y1, centre - r)
            x2y2 = torch.maximum(x2y2, centre + r)
        p = points.view(1, 1, -1, 2)
        deltas = torch.cat([p - x1y1, x2y2 - p], -1)
        return (deltas.amin(-1) > self.eps).to(gt.dtype)
