"""Lightning task of PiLoT: the feature extractor trained end to end through the unrolled JNGO.

Loss (PixLoc style): after every LM iteration, the reprojection error in full-resolution pixels of
the 3D anchors under the current pose vs the true pose, robustified (Cauchy) and clamped, averaged
over anchors and summed over iterations and levels. A sample whose pose entering a level is
already beyond that level's gate contributes nothing there (its gradient would only be noise).
A non-finite loss skips the batch (logged as ``train/nan_skipped``).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from models.geometry import project, split_pose
from train.tasks.base import BaseTask
from uavloc.metrics.pose import pose_errors, summarize_pose_errors


def reprojection_error(anchors: Tensor, T: Tensor, T_gt: Tensor, intrinsics: Tensor) -> tuple[Tensor, Tensor]:
    """Pixel distance [B,M,N] between anchors projected by ``T`` [B,M,4,4] and by ``T_gt`` [B,4,4]; valid mask."""
    R, t = split_pose(T)
    R_gt, t_gt = split_pose(T_gt)
    K = intrinsics[:, None, None, :]
    uv, front = project(anchors[:, None] @ R.transpose(-1, -2) + t[:, :, None], K)
    uv_gt, front_gt = project((anchors @ R_gt.transpose(-1, -2) + t_gt[:, None])[:, None], K)
    return (uv - uv_gt).norm(dim=-1), front & front_gt


class PiLoTTask(BaseTask):
    """Trains ``models.pilot.PiLoT``; validation/test localise with the rotation-aware hypotheses."""

    family = "pilot"

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "epoch",
        scheduler_monitor: str | None = None,
        compile: bool = False,
        loss_scale_px: float = 2.0,
        loss_clamp_px: float = 50.0,
        level_gates_px: Sequence[float] = (1e9, 40.0, 20.0),
        train_with_hypotheses: bool = False,
        log_images_every_n_steps: int = 200,
    ):
        super().__init__(net, optimizer, scheduler, scheduler_interval, scheduler_monitor, compile)
        if len(level_gates_px) != len(net.lm.iterations):
            raise ValueError(
                f"level_gates_px needs one gate per level ({len(net.lm.iterations)}), got {list(level_gates_px)}"
            )
        self._eval: dict[str, list] = defaultdict(list)

    @staticmethod
    def unpack(batch: dict[str, Any]) -> dict[str, Any]:
        """The ``datasets.geoloc.GeoLocPairs`` batch in this task's terms (poses as float64)."""
        K = batch["K"]
        return {
            "query_image": batch["query"],
            "ref_image": batch["reference"],
            "ref_depth": batch["reference_depth"][:, 0],
            "intrinsics": torch.stack([K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2]], -1),
            "T_ref": batch["T_cw_reference"].double(),
            "T_prior": batch["T_cw_prior"].double(),
            "T_query": batch["T_cw"].double(),
            "condition": list(batch.get("condition", ["all"] * K.shape[0])),
            "altitude_m": batch.get("altitude_m"),
        }

    def _localize(self, batch: dict[str, Any], hypotheses: bool):
        return self.net(
            batch["query_image"],
            batch["ref_image"],
            batch["ref_depth"],
            batch["intrinsics"],
            batch["T_ref"],
            batch["T_prior"],
            hypotheses=hypotheses,
        )

    def _loss(self, loc, batch: dict[str, Any]) -> tuple[Tensor, dict[str, Tensor]]:
        hp = self.hparams
        T_gt = loc.to_recentred(batch["T_query"]).to(loc.anchors.dtype)
        K = batch["intrinsics"].to(loc.anchors.dtype)
        scale2 = hp.loss_scale_px**2
        total, count, logs = loc.anchors.new_zeros(()), 0, {}
        level_start = {0: loc.T_init}
        for i, (level, T) in enumerate(loc.lm.iterates):
            if i + 1 < len(loc.lm.iterates) and loc.lm.iterates[i + 1][0] != level:
                level_start[level + 1] = T
        for level, T in loc.lm.iterates:
            err, front = reprojection_error(loc.anchors, T, T_gt, K)
            valid = (front & loc.anchor_valid[:, None]).to(err.dtype)
            rho = scale2 * torch.log1p(err.clamp(max=hp.loss_clamp_px) ** 2 / scale2)
            per_sample = (rho * valid).sum(-1) / valid.sum(-1).clamp(min=1.0)  # [B,M]
            with torch.no_grad():
                start_err, start_front = reprojection_error(loc.anchors, level_start[level], T_gt, K)
                start = (start_err * start_front).sum(-1) / start_front.sum(-1).clamp(min=1)
                gate = (start <= hp.level_gates_px[level]).to(err.dtype)
            total = total + (per_sample * gate).mean()
            count += 1
        with torch.no_grad():
            final_err, final_front = reprojection_error(loc.anchors, loc.lm.T_cw[:, None], T_gt, K)
            init_err, init_front = reprojection_error(loc.anchors, loc.T_init[:, :1], T_gt, K)
            logs["reproj_final_px"] = (
                (final_err * final_front).sum(-1) / final_front.sum(-1).clamp(min=1)
            ).median()
            logs["reproj_init_px"] = (
                (init_err * init_front).sum(-1) / init_front.sum(-1).clamp(min=1)
            ).median()
        return total / max(count, 1), logs

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor | None:
        batch = self.unpack(batch)
        loc = self._localize(batch, hypotheses=self.hparams.train_with_hypotheses)
        loss, logs = self._loss(loc, batch)
        B = batch["query_image"].shape[0]
        if not torch.isfinite(loss):
            self.log("train/nan_skipped", 1.0, batch_size=B)
            return None
        self.log_dict_prefixed("train", {"loss": loss, **logs}, prog_bar=True, batch_size=B)
        every = self.hparams.log_images_every_n_steps
        if every and self.global_step % every == 0:
            self._log_confidence(batch, loc)
        return loss

    def _log_confidence(self, batch: dict[str, Any], loc) -> None:
        """Query image beside its three confidence maps (upsampled), to see that the heads learn."""
        experiment = getattr(self.logger, "experiment", None)
        if not hasattr(experiment, "add_images"):
            return
        image = batch["query_image"][:1].detach().float().cpu()
        maps = [
            torch.nn.functional.interpolate(
                c[:1].detach().float().cpu(), size=image.shape[-2:], mode="nearest"
            )
            for _, c in loc.pyramid_query
        ]
        panel = torch.cat([image] + [m.expand(-1, 3, -1, -1) for m in maps], dim=-1)
        experiment.add_images("train/query_and_confidence_coarse_mid_fine", panel, self.global_step)

    def _eval_step(self, batch: dict[str, Any]) -> None:
        batch = self.unpack(batch)
        loc = self._localize(batch, hypotheses=True)
        T_est = loc.to_world(loc.lm.T_cw).detach().cpu().numpy()
        T_gt = batch["T_query"].double().cpu().numpy()
        T_prior = batch["T_prior"].double().cpu().numpy()
        self._eval["estimate"].append(T_est)
        self._eval["truth"].append(T_gt)
        self._eval["prior"].append(T_prior)
        self._eval["success"].append(torch.isfinite(loc.lm.cost).detach().cpu().numpy())
        B = T_gt.shape[0]
        self._eval["condition"].extend(batch.get("condition", ["all"] * B))
        self._eval["altitude_m"].extend(
            [float(a) for a in batch.get("altitude_m", torch.full((B,), float("nan")))]
        )

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._eval_step(batch)

    def test_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._eval_step(batch)

    def on_validation_epoch_start(self) -> None:
        self._eval = defaultdict(list)

    on_test_epoch_start = on_validation_epoch_start

    def _summaries(self) -> dict[str, dict[str, float]]:
        """Metrics overall and per (condition, altitude band), for the estimate and the prior alone."""
        if not self._eval["truth"]:
            return {}
        est, gt, prior = (np.concatenate(self._eval[k]) for k in ("estimate", "truth", "prior"))
        success = np.concatenate(self._eval["success"])
        condition = np.array(self._eval["condition"])
        altitude = np.array(self._eval["altitude_m"])
        errors, prior_errors = pose_errors(est, gt), pose_errors(prior, gt)
        groups = {"all": np.ones(len(gt), bool)}
        for c in np.unique(condition):
            for a in np.unique(altitude[np.isfinite(altitude)]) if np.isfinite(altitude).any() else [np.nan]:
                mask = (condition == c) & ((altitude == a) if np.isfinite(a) else True)
                groups[f"{c}_{a:g}m" if np.isfinite(a) else str(c)] = mask
        out = {}
        for name, mask in groups.items():
            out[name] = summarize_pose_errors({k: v[mask] for k, v in errors.items()}, success[mask])
            out[f"{name}_prior"] = summarize_pose_errors({k: v[mask] for k, v in prior_errors.items()})
        return out

    def _log_eval(self, prefix: str) -> dict[str, dict[str, float]]:
        summaries = self._summaries()
        if "all" in summaries:
            self.log_dict_prefixed(prefix, summaries["all"], sync_dist=False)
            self.log_dict_prefixed(f"{prefix}/prior", summaries["all_prior"], sync_dist=False)
        self._eval = defaultdict(list)
        return summaries

    def on_validation_epoch_end(self) -> None:
        self._log_eval("val")

    def on_test_epoch_end(self) -> None:
        self.test_summaries = self._log_eval("test")
