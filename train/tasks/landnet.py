"""Lightning task of LandNet and its baselines (PoseNet, the Table 6 ablations): absolute pose regression.

Loss (papers/004 Eq. 16): ``L = Lx exp(-sx) + sx + Lq exp(-sq) + sq`` with ``Lx = ||x - x_hat||`` on
positions normalised by the training set's mean/std in the runway frame, ``Lq = ||q - q_hat/|q_hat| ||``
(the nearer of ``+q``/``-q``), and ``sx``, ``sq`` learned from their configured initial values (Table 7:
sx = 3, sq = 0). Evaluation gathers every rank's predictions, recovers the aircraft pose through the
mount and reports the RMSE of dX, dY, dZ (m) and roll, pitch, yaw (deg) overall and per altitude band
(Tables 3-4), writes ``landnet_results.md`` / ``landnet_results.json`` and a trajectory figure per
approach (Figs. 13-14).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from train.tasks.base import BaseTask
from uavloc.errors import ConfigError
from uavloc.io_atomic import write_json_atomic, write_text_atomic
from uavloc.landing.metrics import BANDS, aircraft_errors, band_rmse, rmse, table3_markdown, table4_markdown
from uavloc.landing.pose import T_rc_from_outputs, aircraft_T_rb


def quaternion_distance(q_hat: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Per-sample ``min(||q - q_hat||, ||q + q_hat||)`` of unit quaternions (q and -q are one rotation)."""
    return torch.minimum((q - q_hat).norm(dim=-1), (q + q_hat).norm(dim=-1))


class LandNetTask(BaseTask):
    """Trains any pose regressor with LandNet's outputs (``models.landnet.LandNet``, ``models.posenet.PoseNet``)."""

    family = "landnet"

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        scheduler_interval: str = "epoch",
        scheduler_monitor: str | None = None,
        compile: bool = False,
        sx: float = 3.0,
        sq: float = 0.0,
        learn_balance: bool = True,
        method_name: str = "LandNet",
        trajectory_plots: bool = True,
    ):
        super().__init__(net, optimizer, scheduler, scheduler_interval, scheduler_monitor, compile)
        self.sx = nn.Parameter(torch.tensor(float(sx)), requires_grad=bool(learn_balance))
        self.sq = nn.Parameter(torch.tensor(float(sq)), requires_grad=bool(learn_balance))
        self._eval: dict[str, list[torch.Tensor]] = defaultdict(list)
        self.eval_figures: dict[str, Any] = {}
        self.last_results: dict[str, Any] = {}

    def setup(self, stage: str) -> None:
        """Refuse data of another image size than the network's (e.g. eval without the training override)."""
        dm = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        want, got = tuple(self.plain_net.image_size), tuple(getattr(dm, "image_size", ()) or ())
        if got and got != want:
            raise ConfigError(
                f"data.image_size={list(got)} but the network takes {list(want)}: pass data.image_size=[{want[0]},{want[1]}]"
            )

    def losses(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        net = self.plain_net
        target = net.normalize(batch["position"])
        lx = (out["position"] - target).norm(dim=-1).mean()
        lq = quaternion_distance(out["quaternion"], batch["quaternion"]).mean()
        loss = lx * torch.exp(-self.sx) + self.sx + lq * torch.exp(-self.sq) + self.sq
        return {"loss": loss, "loss_x": lx, "loss_q": lq}

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        out = self.net(batch["image"])
        losses = self.losses(out, batch)
        self.log_dict_prefixed(
            "train", {**losses, "sx": self.sx.detach(), "sq": self.sq.detach()}, prog_bar=True,
            batch_size=batch["image"].shape[0],
        )  # fmt: skip
        return losses["loss"]

    def _eval_step(self, batch: dict[str, torch.Tensor], prefix: str) -> None:
        out = self.net(batch["image"])
        losses = self.losses(out, batch)
        self.log_dict_prefixed(prefix, losses, sync_dist=True, batch_size=batch["image"].shape[0])
        keep = {
            "position": self.plain_net.denormalize(out["position"]).double(),
            "quaternion": out["quaternion"].double(),
            "T_rc": batch["T_rc"].double(),
            "T_bc": batch["T_bc"].double(),
            "height_ft": torch.as_tensor(batch["height_ft"], device=self.device).double(),
            "approach": torch.as_tensor(batch["approach"], device=self.device),
            "frame": torch.as_tensor(batch["frame"], device=self.device),
            "index": torch.as_tensor(batch["index"], device=self.device),
        }
        for k, v in keep.items():
            self._eval[k].append(v.detach())

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def on_validation_epoch_start(self) -> None:
        self._eval = defaultdict(list)

    on_test_epoch_start = on_validation_epoch_start

    def _gathered(self) -> dict[str, np.ndarray]:
        """All ranks' predictions, de-duplicated by sample index (distributed samplers pad with repeats)."""
        if not self._eval.get("index"):
            return {}
        local = {k: torch.cat(v) for k, v in self._eval.items()}
        self._eval = defaultdict(list)
        gathered = {k: self.all_gather(v) for k, v in local.items()}
        if self.trainer.world_size > 1:
            gathered = {k: v.reshape(-1, *v.shape[2:]) for k, v in gathered.items()}
        arrays = {k: v.cpu().numpy() for k, v in gathered.items()}
        _, first = np.unique(arrays["index"], return_index=True)
        return {k: v[first] for k, v in arrays.items()}

    def evaluate_records(self, data: dict[str, np.ndarray]) -> dict[str, Any]:
        T_est = T_rc_from_outputs(data["position"], data["quaternion"])
        errors = aircraft_errors(T_est, data["T_rc"], data["T_bc"])
        return {"errors": errors, "bands": band_rmse(errors, data["height_ft"]), "T_est": T_est}

    def _log_eval(self, prefix: str) -> dict[str, Any]:
        data = self._gathered()
        if not data:
            return {}
        result = self.evaluate_records(data)
        metrics = {f"rmse_{k}": v for k, v in result["bands"]["all"].items() if k != "frames"}
        for band, _, _ in BANDS:
            r = result["bands"].get(band)
            if r is not None:
                key = band.replace(" ", "_").replace("-", "_")
                metrics.update({f"{key}/rmse_{k}": v for k, v in r.items() if k in ("dx_m", "dy_m", "dz_m")})
        self.log_dict_prefixed(prefix, metrics, sync_dist=False)
        return {**result, "data": data}

    def on_validation_epoch_end(self) -> None:
        self._log_eval("val")

    def on_test_epoch_end(self) -> None:
        result = self._log_eval("test")
        if not result or not self.trainer.is_global_zero:
            return
        name = self.hparams.method_name
        self.last_results = {
            "method": name,
            "bands": result["bands"],
            "approaches": self._per_approach(result),
        }
        out_dir = Path(self.trainer.default_root_dir)
        write_text_atomic(
            out_dir / "landnet_results.md",
            "## Overall (Table 3 layout)\n\n" + table3_markdown({name: result["bands"]["all"]})
            + "\n## By flight height (Table 4 layout)\n\n" + table4_markdown({name: result["bands"]}),
        )  # fmt: skip
        write_json_atomic(out_dir / "landnet_results.json", self.last_results)
        if self.hparams.trajectory_plots:
            self.eval_figures = trajectory_figures(result["data"], result["T_est"], name)

    def _per_approach(self, result: dict[str, Any]) -> dict[str, dict[str, float]]:
        """Overall RMSE of each test approach, by folder name (paired comparisons of methods need them)."""
        data, errors = result["data"], result["errors"]
        dm = getattr(self.trainer, "datamodule", None)
        folders = dm.splits().get("test", []) if hasattr(dm, "splits") else []
        out = {}
        for k in np.unique(data["approach"]):
            folder = Path(folders[int(k)]) if int(k) < len(folders) else None
            name = folder.name if folder is not None else f"approach {int(k)}"
            if name in out and folder is not None:  # same folder name under two parents
                name = str(folder)
            out[name] = rmse(errors, data["approach"] == k)
        return out


def trajectory_figures(data: dict[str, np.ndarray], T_est: np.ndarray, method: str) -> dict[str, Any]:
    """Per approach: aircraft X/Y/Z (runway frame) of truth and estimate against height (Figs. 13-14)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    est = aircraft_T_rb(T_est, data["T_bc"])[:, :3, 3]
    gt = aircraft_T_rb(data["T_rc"], data["T_bc"])[:, :3, 3]
    figures = {}
    for a in np.unique(data["approach"]):
        m = data["approach"] == a
        order = np.argsort(data["frame"][m])
        e, g, h = est[m][order], gt[m][order], data["height_ft"][m][order]
        fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
        axes[0].plot(g[:, 0], g[:, 1], "k-", label="ground truth")
        axes[0].plot(e[:, 0], e[:, 1], "r.", ms=3, label=method)
        axes[0].set_xlabel("X east (m)")
        axes[0].set_ylabel("Y north (m)")
        axes[0].set_title(f"approach {int(a)}: ground track")
        axes[0].legend(fontsize=8)
        for k, label in enumerate(("X (m)", "Y (m)", "Z (m)")):
            ax = axes[k + 1]
            ax.plot(h, g[:, k], "k-")
            ax.plot(h, e[:, k], "r.", ms=3)
            ax.invert_xaxis()
            for _, _hi, lo in BANDS[:-1]:
                ax.axvline(lo, color="0.8", lw=0.8)
            ax.set_xlabel("height above runway (ft)")
            ax.set_ylabel(label)
        fig.tight_layout()
        figures[f"trajectory_approach_{int(a):02d}"] = fig
    return figures
