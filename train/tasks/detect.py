"""Lightning task of the small-target detector (``models.yolo``): YOLOv8 loss, EMA, warm-up + cosine/linear
decay, AdamW/SGD with decay-free norm/bias groups, and COCO evaluation (pycocotools) of held-out data.

Validation and test run the EMA weights (what is exported), decode with NMS at a low confidence
(COCO protocol), map boxes back to original image pixels and score them with ``uavloc.detect.evaluate``:
mAP50/mAP50-95 overall, per class and per size bucket, precision/recall/F1 at the best-F1
confidence, the confusion matrix and the PR / F1-confidence plots; the test pass also logs the
parameter count and GFLOPs at the training image size.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torchvision.ops import batched_nms

from models.yolo_loss import YoloLoss
from train.schedulers import lr_lambda
from train.tasks.base import BaseTask
from uavloc.detect.evaluate import DEFAULT_BUCKETS, coco_map, confusion_matrix, pr_f1_curves


class ModelEMA:
    """Exponential moving average of weights and buffers, ``decay * (1 - exp(-updates / tau))`` (YOLOv5/v8)."""

    def __init__(self, decay: float = 0.9999, tau: float = 2000.0):
        self.decay, self.tau = float(decay), float(tau)

    def factor(self, updates: int) -> float:
        return self.decay * (1 - math.exp(-updates / self.tau))

    @torch.no_grad()
    def update(self, ema: nn.Module, model: nn.Module, updates: int) -> None:
        d = self.factor(updates)
        e_state, m_state = ema.state_dict(), model.state_dict()
        floats = [k for k, v in e_state.items() if v.dtype.is_floating_point]
        e = [e_state[k] for k in floats]
        m = [m_state[k].detach() for k in floats]
        torch._foreach_mul_(e, d)
        torch._foreach_add_(e, m, alpha=1 - d)
        for k, v in e_state.items():  # integer buffers (BN's num_batches_tracked) are copied
            if not v.dtype.is_floating_point:
                v.copy_(m_state[k])


class DetectTask(BaseTask):
    """Trains ``models.yolo.YoloDetector``; see the module docstring."""

    family = "yolo"

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "step",
        scheduler_monitor: str | None = None,
        compile: bool = False,
        loss: Mapping[str, Any] | None = None,
        weight_decay: float = 0.0005,
        nominal_batch_size: int = 64,
        lr_schedule: str = "cosine",
        final_lr_ratio: float = 0.01,
        warmup_epochs: float = 3.0,
        warmup_min_steps: int = 100,
        warmup_bias_lr_ratio: float = 10.0,
        ema: bool = True,
        ema_decay: float = 0.9999,
        ema_tau: float = 2000.0,
        eval_conf_threshold: float = 0.001,
        eval_iou_threshold: float = 0.7,
        eval_max_detections: int = 300,
        eval_multi_label: bool = False,
        plot_conf_threshold: float = 0.25,
        size_buckets: Mapping[str, Sequence[float]] | None = None,
    ):
        super().__init__(net, optimizer, scheduler, scheduler_interval, scheduler_monitor, compile)
        self.criterion = YoloLoss(**dict(loss or {}))
        self.ema_net = copy.deepcopy(self.plain_net).eval() if ema else None
        if self.ema_net is not None:
            for p in self.ema_net.parameters():
                p.requires_grad_(False)
        self.ema_helper = ModelEMA(ema_decay, ema_tau)
        self.buckets = {k: tuple(v) for k, v in (size_buckets or DEFAULT_BUCKETS).items()}
        self._eval: list[dict[str, np.ndarray]] = []
        self.eval_figures: dict[str, Any] = {}

    # --- the network that evaluation and export use ---
    @property
    def plain_net(self) -> nn.Module:
        ema = self.__dict__.get("_modules", {}).get("ema_net")
        return ema if ema is not None else getattr(self.net, "_orig_mod", self.net)

    @property
    def train_net(self) -> nn.Module:
        return getattr(self.net, "_orig_mod", self.net)

    # --- optimisation ---
    def configure_optimizers(self) -> Any:
        decay, no_decay, biases = [], [], []
        for module in self.train_net.modules():
            for name, p in module.named_parameters(recurse=False):
                if not p.requires_grad:
                    continue
                if name == "bias":
                    biases.append(p)
                elif isinstance(module, (nn.BatchNorm2d, nn.GroupNorm, nn.LayerNorm)):
                    no_decay.append(p)
                else:
                    decay.append(p)
        batch = self._batch_size()
        wd = self.hparams.weight_decay * max(batch / self.hparams.nominal_batch_size, 1e-3)
        optimizer = self.optimizer_factory(
            params=[
                {"params": decay, "weight_decay": wd, "kind": "decay"},
                {"params": no_decay, "weight_decay": 0.0, "kind": "norm"},
                {"params": biases, "weight_decay": 0.0, "kind": "bias"},
            ]
        )
        if self.scheduler_factory is not None:  # an explicit torch scheduler from the config wins
            return {"optimizer": optimizer, "lr_scheduler": self.scheduler_config(optimizer)}
        total = int(self.trainer.estimated_stepping_batches) if self._trainer is not None else 1000
        epochs = max(int(self.trainer.max_epochs or 1), 1) if self._trainer is not None else 1
        warm = (
            max(round(self.hparams.warmup_epochs * total / epochs), self.hparams.warmup_min_steps)
            if self.hparams.warmup_epochs > 0
            else 0
        )
        args = (self.hparams.lr_schedule, total, warm, self.hparams.final_lr_ratio)
        lambdas = [
            lr_lambda(*args, start=0.0),
            lr_lambda(*args, start=0.0),
            lr_lambda(*args, start=self.hparams.warmup_bias_lr_ratio),
        ]
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambdas)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

    def _batch_size(self) -> int:
        try:
            return int(self.trainer.datamodule.batch_size) * int(self.trainer.accumulate_grad_batches)
        except AttributeError:
            return self.hparams.nominal_batch_size

    @staticmethod
    def _images(batch: dict[str, torch.Tensor]) -> torch.Tensor:
        # uint8 crosses the host-device link (4x less than float); scaling happens on the device.
        return batch["images"].float().div_(255.0)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        images = self._images(batch)
        maps = self.net(images)
        loss, parts = self.criterion(self.train_net, maps, batch["targets"])
        self.log_dict_prefixed("train", {"loss": loss, **parts}, prog_bar=True, batch_size=images.shape[0])
        return loss

    def on_train_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None:
        if self.ema_net is not None:
            self.ema_helper.update(self.ema_net, self.train_net, self.global_step)

    # --- evaluation ---
    def _eval_step(self, batch: dict[str, torch.Tensor], prefix: str) -> None:
        net = self.plain_net
        net.eval()
        images = self._images(batch)
        with torch.no_grad():
            maps = net(images)
            loss, _ = self.criterion(net, maps, batch["targets"])
            boxes, scores = net.predict(maps)
        self.log(f"{prefix}/loss", loss, sync_dist=True, batch_size=images.shape[0])
        rows = []
        for i in range(images.shape[0]):
            # Multi-label: every (anchor, class) over the threshold, as uavloc.detect.decode does.
            if self.hparams.eval_multi_label:
                anchor, c = (scores[i] >= self.hparams.eval_conf_threshold).nonzero(as_tuple=True)
                b, s = boxes[i][anchor], scores[i][anchor, c]
            else:
                s, c = scores[i].max(1)
                keep = s >= self.hparams.eval_conf_threshold
                b, s, c = boxes[i][keep], s[keep], c[keep]
            if len(s) > 30000:
                top = s.topk(30000).indices
                b, s, c = b[top], s[top], c[top]
            kept = batched_nms(b.float(), s.float(), c, self.hparams.eval_iou_threshold)[
                : self.hparams.eval_max_detections
            ]
            b, s, c = b[kept], s[kept], c[kept]
            pad = batch["pad"][i].to(b.dtype)
            b = (b - pad.repeat(2)) / batch["scale"][i].to(b.dtype)
            h, w = batch["orig_hw"][i].tolist()
            b[:, [0, 2]] = b[:, [0, 2]].clamp(0, w)
            b[:, [1, 3]] = b[:, [1, 3]].clamp(0, h)
            image_id = float(batch["image_id"][i])
            rows.append(
                torch.cat([torch.full_like(s[:, None], image_id), c[:, None].to(b.dtype), b, s[:, None]], 1)
            )
        gt = batch["gt"].clone()
        gt[:, 0] = batch["image_id"][gt[:, 0].long()].to(gt.dtype)
        self._eval.append(
            {
                "pred": torch.cat(rows).float().cpu().numpy() if rows else np.zeros((0, 7), np.float32),
                "gt": gt.float().cpu().numpy(),
                "image_id": batch["image_id"].cpu().numpy(),
            }
        )

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def on_validation_epoch_start(self) -> None:
        self._eval = []

    on_test_epoch_start = on_validation_epoch_start

    def _gathered(self) -> dict[str, np.ndarray]:
        """Every rank's predictions and ground truth, de-duplicated by image id (samplers pad with repeats)."""
        local = {
            k: np.concatenate([e[k] for e in self._eval]) if self._eval else np.zeros((0, w), np.float32)
            for k, w in (("pred", 7), ("gt", 6))
        }
        local["image_id"] = (
            np.concatenate([e["image_id"] for e in self._eval]) if self._eval else np.zeros(0, np.int64)
        )
        self._eval = []
        if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
            parts: list[Any] = [None] * dist.get_world_size()
            dist.all_gather_object(parts, local)
        else:
            parts = [local]
        seen: set[int] = set()
        out: dict[str, list[np.ndarray]] = {"pred": [], "gt": [], "image_id": []}
        for part in parts:
            fresh = np.asarray([i for i in np.unique(part["image_id"]) if int(i) not in seen], dtype=np.int64)
            seen.update(int(i) for i in fresh)
            out["pred"].append(part["pred"][np.isin(part["pred"][:, 0], fresh)])
            out["gt"].append(part["gt"][np.isin(part["gt"][:, 0], fresh)])
            out["image_id"].append(fresh)
        return {k: np.concatenate(v) for k, v in out.items()}

    def _metrics(self, data: dict[str, np.ndarray]) -> tuple[dict[str, float], dict[str, Any]]:
        names = list(self.plain_net.class_names)
        coco = coco_map(
            data["gt"], data["pred"], data["image_id"], names, self.buckets, self.hparams.eval_max_detections
        )
        curves = pr_f1_curves(data["gt"], data["pred"])
        pr = coco.pop("_pr_curves", None)
        metrics = {k: v for k, v in coco.items() if not (isinstance(v, float) and math.isnan(v))}
        metrics.update(
            precision=curves["best_precision"], recall=curves["best_recall"], f1=curves["best_f1"], best_conf=curves["best_conf"],
            n_images=float(len(data["image_id"])), n_targets=float(len(data["gt"])),
        )  # fmt: skip
        return metrics, {"curves": curves, "pr": pr}

    def on_validation_epoch_end(self) -> None:
        data = self._gathered()
        if self.trainer.sanity_checking:
            return
        metrics, _ = self._metrics(data)
        self.log_dict_prefixed(
            "val",
            {k: metrics[k] for k in ("mAP50", "mAP50_95", "precision", "recall") if k in metrics},
            sync_dist=False,
        )

    def on_test_epoch_end(self) -> None:
        data = self._gathered()
        metrics, extra = self._metrics(data)
        metrics.update(self.complexity())
        self.log_dict_prefixed("test", metrics, sync_dist=False)
        self.test_results = {"metrics": metrics}
        if self.trainer.is_global_zero:
            self.eval_figures = self._figures(data, extra)

    def complexity(self) -> dict[str, float]:
        """Parameters (millions) and GFLOPs of one forward at the training image size."""
        from torch.utils.flop_counter import FlopCounterMode

        net = self.plain_net
        params = sum(p.numel() for p in net.parameters())
        x = torch.zeros(1, 3, net.image_size, net.image_size, device=next(net.parameters()).device)
        with torch.no_grad(), FlopCounterMode(display=False) as counter:
            net(x)
        return {"params_m": params / 1e6, "gflops": counter.get_total_flops() / 1e9}

    def _figures(self, data: dict[str, np.ndarray], extra: dict[str, Any]) -> dict[str, Any]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = list(self.plain_net.class_names)
        figures: dict[str, Any] = {}
        pr = extra.get("pr")
        if pr is not None:
            fig, ax = plt.subplots(figsize=(5, 5))
            recall = np.linspace(0, 1, pr.shape[0])
            for k, name in enumerate(names):
                if np.all(pr[:, k] < 0):
                    continue
                ax.plot(recall, np.clip(pr[:, k], 0, 1), label=name)
            ax.set_xlabel("recall")
            ax.set_ylabel("precision")
            ax.set_title("Precision-recall at IoU 0.5 (pycocotools)")
            ax.legend(loc="lower left")
            fig.tight_layout()
            figures["pr_curve"] = fig
        curves = extra["curves"]
        fig, ax = plt.subplots(figsize=(5, 4))
        for key in ("precision", "recall", "f1"):
            ax.plot(curves["confidence"], curves[key], label=key)
        ax.axvline(curves["best_conf"], color="k", ls=":", lw=0.8)
        ax.set_xlabel("confidence threshold")
        ax.set_title(f"F1 {curves['best_f1']:.3f} at confidence {curves['best_conf']:.2f}")
        ax.legend()
        fig.tight_layout()
        figures["f1_confidence"] = fig
        matrix = confusion_matrix(data["gt"], data["pred"], len(names), self.hparams.plot_conf_threshold)
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.imshow(matrix, cmap="Blues")
        labels = [*names, "background"]
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right")
        ax.set_yticks(range(len(labels)), labels)
        for (i, j), v in np.ndenumerate(matrix):
            ax.text(j, i, str(v), ha="center", va="center", fontsize=8)
        ax.set_xlabel("true")
        ax.set_ylabel("predicted")
        ax.set_title(f"Confusion matrix (conf >= {self.hparams.plot_conf_threshold}, IoU 0.45)")
        fig.tight_layout()
        figures["confusion_matrix"] = fig
        return figures
