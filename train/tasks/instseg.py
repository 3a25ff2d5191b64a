"""Lightning task of Mask R-CNN-lite: torchvision's losses, COCO bbox/segm mAP by pycocotools, figures.

Training logs every loss torchvision returns (``loss_mask`` among them), the box head's
classification accuracy (mmdetection's ``acc``, as the thesis plots) and the learning rate (the
LearningRateMonitor callback). Validation/test run the detector in eval mode, turn each image's
detections into COCO results (RLE masks) and its targets into COCO ground truth, gather both from
every rank (``all_gather_object``), drop the repeats a distributed sampler pads with, and score
them with pycocotools: ``{bbox,segm}_{mAP,mAP50,mAP75}`` plus per-class AP on test. The test pass
also draws predictions (boxes, masks, labels, scores) on a few images for TensorBoard / plots/.

The default schedule is the thesis's 1x recipe: SGD lr 0.02, weight decay 5e-4, linear warm-up
over ``warmup_iters`` steps, x0.1 at epochs 8 and 11 of 12 (`warmup_multistep`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from datasets.instseg.coco_eval import coco_map, encode_masks, predictions_to_coco
from train.tasks.base import BaseTask


def warmup_multistep(
    optimizer: torch.optim.Optimizer,
    steps_per_epoch: int,
    warmup_iters: int = 500,
    warmup_factor: float = 0.001,
    milestones: Sequence[int] = (8, 11),
    gamma: float = 0.1,
) -> torch.optim.lr_scheduler.LambdaLR:
    """Per-step LR factor: linear warm-up from ``warmup_factor``, then ``gamma`` at each milestone epoch."""
    bounds = [int(m) * max(int(steps_per_epoch), 1) for m in milestones]

    def factor(step: int) -> float:
        warm = 1.0
        if step < warmup_iters:
            alpha = step / max(warmup_iters, 1)
            warm = warmup_factor * (1 - alpha) + alpha
        return warm * gamma ** sum(step >= b for b in bounds)

    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


@contextlib.contextmanager
def box_head_accuracy() -> Iterator[list[torch.Tensor]]:
    """Record the RoI classification accuracy of one training forward (torchvision keeps it internal)."""
    from torchvision.models.detection import roi_heads

    original = roi_heads.fastrcnn_loss
    found: list[torch.Tensor] = []

    def wrapped(class_logits, box_regression, labels, regression_targets):
        target = torch.cat(labels, dim=0)
        found.append((class_logits.argmax(1) == target).float().mean().detach())
        return original(class_logits, box_regression, labels, regression_targets)

    roi_heads.fastrcnn_loss = wrapped
    try:
        yield found
    finally:
        roi_heads.fastrcnn_loss = original


def _targets_for_model(targets: list[dict[str, torch.Tensor]]) -> list[dict[str, torch.Tensor]]:
    return [{k: t[k] for k in ("boxes", "labels", "masks")} for t in targets]


class InstanceSegTask(BaseTask):
    """Trains ``models.maskrcnn_lite.MaskRCNNLite``; evaluates COCO mAP on held-out images."""

    family = "maskrcnn"

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "step",
        scheduler_monitor: str | None = None,
        compile: bool = False,
        mask_threshold: float = 0.5,
        n_figures: int = 4,
        figure_score_threshold: float = 0.5,
    ):
        super().__init__(net, optimizer, scheduler, scheduler_interval, scheduler_monitor, compile)
        self.example_input_array = None  # list inputs; no model summary by example
        self._per_image: dict[int, tuple[list, list, tuple[int, int]]] = {}
        self._figure_samples: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
        self.eval_figures: dict[str, Any] = {}

    def training_step(self, batch, batch_idx: int) -> torch.Tensor:
        images, targets = batch
        with box_head_accuracy() as accuracy:
            losses = self.net(images, _targets_for_model(targets))
        loss = sum(losses.values())
        logged = {"loss": loss, **losses}
        if accuracy:
            logged["accuracy"] = accuracy[-1]
        self.log_dict_prefixed("train", logged, prog_bar=False, batch_size=len(images))
        return loss

    # --- evaluation ---
    @property
    def class_names(self) -> list[str]:
        return list(self.plain_net.class_names)

    def on_validation_epoch_start(self) -> None:
        # image_id -> (COCO results, COCO ground-truth annotations, (height, width)); keyed by image so
        # the repeats a distributed sampler pads with overwrite themselves instead of counting twice.
        self._per_image: dict[int, tuple[list, list, tuple[int, int]]] = {}
        self._figure_samples = []

    on_test_epoch_start = on_validation_epoch_start

    def _eval_step(self, batch, collect_figures: bool) -> None:
        images, targets = batch
        outputs = self.net(images)
        labels = range(1, self.plain_net.n_classes + 1)  # evaluation runs in label space
        for image, target, out in zip(images, targets, outputs):
            image_id = int(target["image_id"])
            out = {k: v.detach().cpu().numpy() for k, v in out.items()}
            results = predictions_to_coco(
                image_id,
                out["boxes"],
                out["labels"],
                out["scores"],
                out["masks"],
                labels,
                self.hparams.mask_threshold,
            )
            gt = []
            boxes = target["boxes"].cpu().numpy().astype(np.float64)
            for rle, box, label, crowd, area in zip(
                encode_masks(target["masks"].cpu().numpy()),
                boxes,
                target["labels"].cpu().numpy(),
                target["iscrowd"].cpu().numpy(),
                target["area"].cpu().numpy(),
            ):
                x1, y1, x2, y2 = box.tolist()
                gt.append(
                    {
                        "image_id": image_id,
                        "category_id": int(label),
                        "bbox": [x1, y1, x2 - x1, y2 - y1],
                        "segmentation": rle,
                        "area": float(area),
                        "iscrowd": int(crowd),
                    }
                )
            h, w = image.shape[-2:]
            self._per_image[image_id] = (results, gt, (int(h), int(w)))
            if collect_figures and len(self._figure_samples) < self.hparams.n_figures:
                rgb = (image.detach().cpu().permute(1, 2, 0).numpy() * 255).clip(0, 255).astype(np.uint8)
                self._figure_samples.append((rgb, out))

    def validation_step(self, batch, batch_idx: int) -> None:
        self._eval_step(batch, collect_figures=False)

    def test_step(self, batch, batch_idx: int) -> None:
        self._eval_step(batch, collect_figures=True)

    def _gathered(self) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        """COCO ground truth and results of all ranks, each image once."""
        if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
            parts: list[Any] = [None] * dist.get_world_size()
            dist.all_gather_object(parts, self._per_image)
        else:
            parts = [self._per_image]
        merged: dict[int, tuple[list, list, tuple[int, int]]] = {}
        for part in parts:
            for image_id, entry in part.items():
                merged.setdefault(image_id, entry)
        results, annotations = [], []
        for image_id in sorted(merged):
            results += merged[image_id][0]
            annotations += merged[image_id][1]
        for k, a in enumerate(annotations):
            a["id"] = k + 1
        ground_truth = {
            "images": [
                {"id": i, "height": merged[i][2][0], "width": merged[i][2][1]} for i in sorted(merged)
            ],
            "annotations": annotations,
            "categories": [{"id": k + 1, "name": n} for k, n in enumerate(self.class_names)],
        }
        return ground_truth, results

    def _metrics(self, per_class: bool) -> dict[str, float]:
        ground_truth, results = self._gathered()
        metrics = coco_map(ground_truth, results)
        if not per_class:
            metrics = {k: v for k, v in metrics.items() if "/" not in k}
        metrics["n_images"] = float(len(ground_truth["images"]))
        metrics["n_detections"] = float(len(results))
        return metrics

    def on_validation_epoch_end(self) -> None:
        if self.trainer.sanity_checking:
            return
        self.log_dict_prefixed("val", self._metrics(per_class=False), sync_dist=False)

    def on_test_epoch_end(self) -> None:
        self.log_dict_prefixed("test", self._metrics(per_class=True), sync_dist=False)
        if self.trainer.is_global_zero and self._figure_samples:
            self.eval_figures = {"predictions": self._prediction_figure()}

    def _prediction_figure(self):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from uavloc.segments.extraction import LABEL_PALETTE

        n = len(self._figure_samples)
        fig, axes = plt.subplots(1, n, figsize=(5 * n, 4), squeeze=False)
        thr = self.hparams.figure_score_threshold
        for ax, (rgb, out) in zip(axes[0], self._figure_samples):
            shown = rgb.astype(np.float64)
            keep = out["scores"] >= thr
            for mask, label in zip(out["masks"][keep, 0] > 0.5, out["labels"][keep]):
                colour = LABEL_PALETTE[(int(label) - 1) % len(LABEL_PALETTE)]
                shown[mask] = 0.5 * shown[mask] + 0.5 * colour
            ax.imshow(shown.astype(np.uint8))
            for box, label, score in zip(out["boxes"][keep], out["labels"][keep], out["scores"][keep]):
                x1, y1, x2, y2 = box
                colour = LABEL_PALETTE[(int(label) - 1) % len(LABEL_PALETTE)] / 255.0
                ax.add_patch(plt.Rectangle((x1, y1), x2 - x1, y2 - y1, fill=False, color=colour, lw=1.5))
                ax.text(
                    x1,
                    y1,
                    f"{self.class_names[int(label) - 1]} {score:.2f}",
                    color="white",
                    fontsize=7,
                    bbox=dict(facecolor=colour, alpha=0.7, pad=1, lw=0),
                )
            ax.set_axis_off()
        fig.tight_layout()
        return fig
