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
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from models.geometry import project, split_pose
from models.pilot import grey_pyramid
from train.tasks.base import BaseTask
from uavloc.io_atomic import write_text_atomic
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
        baselines: Sequence[str] = (),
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

    def _eval_step(self, batch: dict[str, Any], baselines: bool) -> None:
        batch = self.unpack(batch)
        B = batch["query_image"].shape[0]
        estimates: dict[str, tuple[Tensor | np.ndarray, np.ndarray]] = {}
        loc = self._localize(batch, hypotheses=True)
        estimates["pilot"] = (loc.to_world(loc.lm.T_cw), torch.isfinite(loc.lm.cost))
        if baselines:
            for method in self.hparams.baselines:
                estimates[method] = self._baseline(method, batch)
        for method, (T, ok) in estimates.items():
            T = T.detach().cpu().numpy() if isinstance(T, Tensor) else T
            ok = ok.detach().cpu().numpy() if isinstance(ok, Tensor) else ok
            self._eval[f"estimate/{method}"].append(T)
            self._eval[f"success/{method}"].append(ok)
        self._eval["truth"].append(batch["T_query"].cpu().numpy())
        self._eval["prior"].append(batch["T_prior"].cpu().numpy())
        self._eval["condition"].extend(batch["condition"])
        altitude = batch["altitude_m"] if batch["altitude_m"] is not None else torch.full((B,), float("nan"))
        self._eval["altitude_m"].extend(float(a) for a in altitude)

    def _baseline(
        self, method: str, batch: dict[str, Any]
    ) -> tuple[Tensor | np.ndarray, Tensor | np.ndarray]:
        """The baselines of the issue, run on the same pairs: JNGO ablations and feature matching + PnP."""
        if method == "single_hypothesis":
            loc = self._localize(batch, hypotheses=False)
            return loc.to_world(loc.lm.T_cw), torch.isfinite(loc.lm.cost)
        if method == "grey_lm":
            loc = self.net.localize_pyramids(
                grey_pyramid(batch["query_image"]), grey_pyramid(batch["ref_image"]), batch["ref_image"],
                batch["ref_depth"], batch["intrinsics"], batch["T_ref"], batch["T_prior"], hypotheses=True,
            )  # fmt: skip
            return loc.to_world(loc.lm.T_cw), torch.isfinite(loc.lm.cost)
        if method in ("sift_pnp", "orb_pnp"):
            from uavloc.localization.feature_pnp import feature_pnp

            to_u8 = lambda x: (x.permute(1, 2, 0).cpu().numpy() * 255).round().astype(np.uint8)  # noqa: E731
            out, ok = [], []
            for i in range(batch["query_image"].shape[0]):
                fx, fy, cx, cy = batch["intrinsics"][i].tolist()
                K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
                T_ref = batch["T_ref"][i].cpu().numpy()
                result = feature_pnp(
                    to_u8(batch["query_image"][i]), to_u8(batch["ref_image"][i]),
                    batch["ref_depth"][i].cpu().numpy(), K, T_ref, method=method.split("_")[0],
                )  # fmt: skip
                out.append(result.T_cw if result.T_cw is not None else batch["T_prior"][i].cpu().numpy())
                ok.append(result.T_cw is not None)
            return np.stack(out), np.array(ok)
        raise ValueError(
            f"unknown baseline {method!r}; choose from single_hypothesis, grey_lm, sift_pnp, orb_pnp"
        )

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._eval_step(batch, baselines=False)

    def test_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._eval_step(batch, baselines=bool(self.hparams.baselines))

    def on_validation_epoch_start(self) -> None:
        self._eval = defaultdict(list)

    on_test_epoch_start = on_validation_epoch_start

    def _gather(self) -> dict[str, np.ndarray]:
        """This epoch's evaluation records from every rank, concatenated."""
        local = {
            k: (np.concatenate(v) if k.startswith(("estimate", "success", "truth", "prior")) else np.array(v))
            for k, v in self._eval.items()
        }
        if self.trainer.world_size > 1:
            parts = [None] * self.trainer.world_size
            torch.distributed.all_gather_object(parts, local)
            local = {k: np.concatenate([p[k] for p in parts]) for k in local}
        return local

    def _summaries(self, records: dict[str, np.ndarray]) -> dict[str, dict[str, dict[str, float]]]:
        """{method: {group: metrics}} overall and per (condition, altitude), the prior as a method too."""
        gt, condition, altitude = records["truth"], records["condition"], records["altitude_m"]
        methods = {m.split("/", 1)[1]: records[m] for m in records if m.startswith("estimate/")}
        methods["prior"] = records["prior"]
        groups = {"all": np.ones(len(gt), bool)}
        for c in np.unique(condition):
            for a in np.unique(altitude[np.isfinite(altitude)]):
                groups[f"{c}_{a:g}m"] = (condition == c) & (altitude == a)
        out: dict[str, dict[str, dict[str, float]]] = {}
        for method, T in methods.items():
            errors = pose_errors(T, gt)
            success = records.get(f"success/{method}")
            out[method] = {
                name: summarize_pose_errors(
                    {k: v[mask] for k, v in errors.items()}, None if success is None else success[mask]
                )
                for name, mask in groups.items()
                if mask.any()
            }
        return out

    def _log_eval(self, prefix: str) -> dict[str, Any]:
        if not self._eval.get("truth"):
            return {}
        records = self._gather()
        summaries = self._summaries(records)
        self.log_dict_prefixed(prefix, summaries["pilot"]["all"], sync_dist=False)
        for method, groups in summaries.items():
            if method != "pilot":
                self.log_dict_prefixed(f"{prefix}/{method}", groups["all"], sync_dist=False)
        self._eval = defaultdict(list)
        return {"summaries": summaries, "records": records}

    def on_validation_epoch_end(self) -> None:
        self._log_eval("val")

    def on_test_epoch_end(self) -> None:
        result = self._log_eval("test")
        if not result or not self.trainer.is_global_zero:
            return
        self.eval_figures = {"convergence_basin": convergence_basin_figure(result["records"])}
        out_dir = Path(self.trainer.default_root_dir)
        write_text_atomic(out_dir / "pilot_results.md", results_markdown(result["summaries"]))


def results_markdown(summaries: dict[str, dict[str, dict[str, float]]]) -> str:
    """One table: rows = (group, method), columns = medians, joint recalls and success rate."""
    head = "| group | method | median t (m) | median R (deg) | median yaw (deg) | R@1m1deg | R@3m3deg | R@5m5deg | success |"
    lines = [head, "|" + "---|" * 9]
    groups = sorted({g for m in summaries.values() for g in m}, key=lambda g: (g != "all", g))
    for group in groups:
        for method in summaries:
            m = summaries[method].get(group)
            if m is None:
                continue
            cells = [
                m["median_translation_m"],
                m["median_rotation_deg"],
                m["median_yaw_deg"],
                m["recall_1m_1deg"],
                m["recall_3m_3deg"],
                m["recall_5m_5deg"],
                m["success_rate"],
            ]
            lines.append(
                f"| {group} | {method} | "
                + " | ".join("-" if not np.isfinite(c) else f"{c:.3g}" for c in cells)
                + " |"
            )
    return "\n".join(lines) + "\n"


def convergence_basin_figure(records: dict[str, np.ndarray]):
    """Final translation/rotation error of PiLoT vs the prior's error along each of the 6 axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavloc.geometry.se3 import invert, se3_log

    gt, prior, est = records["truth"], records["prior"], records["estimate/pilot"]
    twist = se3_log(prior @ invert(gt))  # [w, v] in the camera frame: the prior's error per axis
    errors = pose_errors(est, gt)
    labels = [
        "rot x / pitch (deg)",
        "rot y / yaw (deg)",
        "rot z / roll (deg)",
        "t x (m)",
        "t y (m)",
        "t z (m)",
    ]
    fig, axes = plt.subplots(2, 6, figsize=(20, 6), sharey="row")
    for axis in range(6):
        x = np.degrees(twist[:, axis]) if axis < 3 else twist[:, axis]
        axes[0, axis].scatter(np.abs(x), errors["translation_m"], s=6)
        axes[1, axis].scatter(np.abs(x), errors["rotation_deg"], s=6, color="tab:orange")
        axes[1, axis].set_xlabel(f"|initial {labels[axis]}|")
    axes[0, 0].set_ylabel("final translation error (m)")
    axes[1, 0].set_ylabel("final rotation error (deg)")
    for ax in axes.flat:
        ax.set_yscale("log")
    fig.suptitle("PiLoT convergence basin: final error vs initial error per axis")
    fig.tight_layout()
    return fig
