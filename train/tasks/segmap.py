"""Lightning task of the SegMap descriptor: identity classification + weighted voxel reconstruction.

Validation and test run on segments never seen in training (the classifier cannot name them), so
they measure what matters at run time: whether descriptors of two observations of one segment lie
closer than those of different segments (pair ROC AUC, top-k retrieval). The test pass also scores
the eigenvalue-feature baseline on the very same observations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from train.tasks.base import BaseTask
from uavloc.metrics.retrieval import pair_distances, pair_roc_auc, retrieval_topk, roc_curve, standardize


def weighted_reconstruction_bce(
    logits: torch.Tensor, target: torch.Tensor, occupied_weight: float
) -> torch.Tensor:
    """segmappy's reconstruction loss: BCE weighting occupied voxels ``w`` and empty ones ``1 - w``."""
    weight = occupied_weight * target + (1.0 - occupied_weight) * (1.0 - target)
    return F.binary_cross_entropy_with_logits(logits, target, weight=weight)


class SegMapTask(BaseTask):
    """Trains ``models.segmap.SegMapNet`` and evaluates its descriptors against the eigenvalue baseline."""

    family = "segmap"

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "epoch",
        scheduler_monitor: str | None = None,
        compile: bool = False,
        loss_c_weight: float = 1.0,
        loss_r_weight: float = 200.0,
        occupied_weight: float = 0.9,
        retrieval_ks: Sequence[int] = (1, 5),
        max_eval_pairs: int = 2_000_000,
    ):
        super().__init__(net, optimizer, scheduler, scheduler_interval, scheduler_monitor, compile)
        self.retrieval_ks = tuple(int(k) for k in retrieval_ks)
        self._eval_outputs: list[dict[str, torch.Tensor]] = []
        self.eval_figures: dict[str, Any] = {}

    def _reconstruction_loss(self, out: dict[str, torch.Tensor], voxels: torch.Tensor) -> torch.Tensor:
        return weighted_reconstruction_bce(out["reconstruction_logits"], voxels, self.hparams.occupied_weight)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        out = self.net(batch["voxels"], batch["scales"])
        loss_c = F.cross_entropy(out["logits"], batch["target"])
        loss_r = self._reconstruction_loss(out, batch["voxels"])
        loss = self.hparams.loss_c_weight * loss_c + self.hparams.loss_r_weight * loss_r
        accuracy = (out["logits"].argmax(1) == batch["target"]).float().mean()
        self.log_dict_prefixed(
            "train",
            {"loss": loss, "loss_c": loss_c, "loss_r": loss_r, "accuracy": accuracy},
            prog_bar=True,
            batch_size=batch["voxels"].shape[0],
        )
        return loss

    def _eval_step(self, batch: dict[str, torch.Tensor], prefix: str) -> None:
        out = self.net(batch["voxels"], batch["scales"])
        loss_r = self._reconstruction_loss(out, batch["voxels"])
        self.log(f"{prefix}/loss_r", loss_r, sync_dist=True, batch_size=batch["voxels"].shape[0])
        keep = {
            "descriptor": out["descriptor"].float(),
            "segment_id": batch["segment_id"],
            "index": batch["index"],
        }
        if "eigen" in batch:
            keep["eigen"] = batch["eigen"].float()
        self._eval_outputs.append({k: v.detach() for k, v in keep.items()})

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def on_validation_epoch_start(self) -> None:
        self._eval_outputs = []

    on_test_epoch_start = on_validation_epoch_start

    def _gathered(self) -> dict[str, np.ndarray]:
        """All ranks' eval outputs, de-duplicated (distributed samplers pad with repeats)."""
        if not self._eval_outputs:
            return {}
        local = {k: torch.cat([o[k] for o in self._eval_outputs]) for k in self._eval_outputs[0]}
        self._eval_outputs = []
        gathered = {k: self.all_gather(v) for k, v in local.items()}
        if self.trainer.world_size > 1:
            gathered = {k: v.reshape(-1, *v.shape[2:]) for k, v in gathered.items()}
        arrays = {k: v.cpu().numpy() for k, v in gathered.items()}
        _, first = np.unique(arrays["index"], return_index=True)
        return {k: v[first] for k, v in arrays.items()}

    def _descriptor_metrics(
        self, embeddings: np.ndarray, ids: np.ndarray, name: str = ""
    ) -> dict[str, float]:
        topk = retrieval_topk(embeddings, ids, self.retrieval_ks)
        metrics = {f"{name}roc_auc": pair_roc_auc(embeddings, ids, self.hparams.max_eval_pairs, seed=0)}
        metrics.update({f"{name}top{k}": v for k, v in topk.items()})
        return metrics

    def on_validation_epoch_end(self) -> None:
        data = self._gathered()
        if data:
            metrics = self._descriptor_metrics(data["descriptor"], data["segment_id"])
            self.log_dict_prefixed("val", metrics, sync_dist=False)

    def on_test_epoch_end(self) -> None:
        data = self._gathered()
        if not data:
            return
        metrics = self._descriptor_metrics(data["descriptor"], data["segment_id"])
        if "eigen" in data:
            eigen = standardize(data["eigen"])
            metrics.update(self._descriptor_metrics(eigen, data["segment_id"], name="eigen_"))
            metrics["roc_auc_gain"] = metrics["roc_auc"] / metrics["eigen_roc_auc"] - 1.0
        metrics["n_observations"] = float(len(data["segment_id"]))
        metrics["n_segments"] = float(len(np.unique(data["segment_id"])))
        self.log_dict_prefixed("test", metrics, sync_dist=False)
        self.eval_figures = self._figures(data)

    def _figures(self, data: dict[str, np.ndarray]) -> dict[str, Any]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ids = data["segment_id"]
        candidates = {"CNN descriptor": data["descriptor"]}
        if "eigen" in data:
            candidates["eigenvalue features"] = standardize(data["eigen"])
        roc, ax = plt.subplots(figsize=(5, 5))
        hist, axes = plt.subplots(1, len(candidates), figsize=(5 * len(candidates), 4), squeeze=False)
        for (label, emb), hax in zip(candidates.items(), axes[0]):
            dist, same = pair_distances(emb, ids, self.hparams.max_eval_pairs, seed=0)
            fpr, tpr = roc_curve(-dist, same)
            ax.plot(
                fpr, tpr, label=f"{label} (AUC {pair_roc_auc(emb, ids, self.hparams.max_eval_pairs):.3f})"
            )
            hax.hist(dist[same], bins=50, alpha=0.6, density=True, label="same segment")
            hax.hist(dist[~same], bins=50, alpha=0.6, density=True, label="different segments")
            hax.set_title(label)
            hax.set_xlabel("L2 distance")
            hax.legend()
        ax.plot([0, 1], [0, 1], "k:", lw=0.8)
        ax.set_xlabel("false positive rate")
        ax.set_ylabel("true positive rate")
        ax.set_title("Same-segment pairs on unseen segments")
        ax.legend(loc="lower right")
        roc.tight_layout()
        hist.tight_layout()
        return {"roc": roc, "distance_histograms": hist}
