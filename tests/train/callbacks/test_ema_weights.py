"""callbacks=ema: the checkpoint holds the EMA (float64 reference, timm's decay schedule), the test after fit
scores it, resume is exact."""

from __future__ import annotations

import pytest
import pytorch_lightning as pl
import torch
from timm.utils.model_ema import ModelEmaV3
from torch import nn
from torch.utils.data import DataLoader, TensorDataset

from train.callbacks import EMAWeights
from train.checkpoint_io import AtomicCheckpointIO
from uavloc.errors import ConfigError

DECAY = 0.6  # low enough that the warm-up reaches the cap within the 6 steps


class Regressor(pl.LightningModule):
    """Linear + BatchNorm regression: parameters and buffers, both averaged."""

    def __init__(self):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4), nn.Linear(4, 1))
        self.test_losses: list[float] = []

    def training_step(self, batch, batch_idx):
        x, y = batch
        return nn.functional.mse_loss(self.net(x), y)

    def validation_step(self, batch, batch_idx):
        x, y = batch
        self.log("val/loss", nn.functional.mse_loss(self.net(x), y))

    def test_step(self, batch, batch_idx):
        x, y = batch
        loss = nn.functional.mse_loss(self.net(x), y)
        self.test_losses.append(float(loss))
        self.log("test/loss", loss)

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


class RawRecorder(pl.Callback):
    """The raw (training) state after every optimizer step, before EMAWeights sees it."""

    def __init__(self):
        self.states: list[dict[str, torch.Tensor]] = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.states.append(
            {
                k: v.detach().double() if v.is_floating_point() else v.clone()
                for k, v in pl_module.state_dict().items()
            }
        )


def _data(n=24):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(n, 3, generator=g)
    y = x @ torch.tensor([[1.0], [-2.0], [0.5]]) + 0.1 * torch.randn(n, 1, generator=g)
    return DataLoader(TensorDataset(x, y), batch_size=8)


def _trainer(tmp_path, callbacks, **kw):
    return pl.Trainer(
        default_root_dir=tmp_path,
        callbacks=callbacks,
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        accelerator="cpu",
        plugins=[AtomicCheckpointIO()],
        **kw,
    )


def _reference_ema(states, warmup_power):
    """float64 EMA with timm's ModelEmaV3 decay at each optimizer step (its first step copies);
    integer buffers (BatchNorm's step count) follow the model."""
    timm_ema = ModelEmaV3(
        nn.Linear(1, 1), decay=DECAY, use_warmup=warmup_power is not None, warmup_power=warmup_power or 1.0
    )
    avg = {k: v.clone() for k, v in states[0].items()}
    for step, state in enumerate(states[1:], start=2):
        d = timm_ema.get_decay(step)
        for k, v in state.items():
            avg[k] = d * avg[k] + (1 - d) * v if v.is_floating_point() else v.clone()
    return avg


@pytest.mark.parametrize("warmup_power", [0.75, None])
def test_checkpoint_holds_the_ema_and_test_after_fit_scores_it(tmp_path, warmup_power):
    pl.seed_everything(0)
    model, recorder = Regressor(), RawRecorder()
    ckpt = pl.callbacks.ModelCheckpoint(dirpath=tmp_path / "ckpt", filename="best", monitor="val/loss")
    ema = EMAWeights(decay=DECAY, warmup_power=warmup_power)
    trainer = _trainer(tmp_path, [recorder, ema, ckpt], max_epochs=2)
    data = _data()
    trainer.fit(model, train_dataloaders=data, val_dataloaders=data)
    assert len(recorder.states) == 6
    saved = torch.load(ckpt.best_model_path, map_location="cpu", weights_only=True)
    reference = _reference_ema(recorder.states[: saved["global_step"]], warmup_power)
    for k, v in reference.items():
        torch.testing.assert_close(saved["state_dict"][k].to(v.dtype), v, rtol=1e-5, atol=1e-6, msg=k)
    raw = recorder.states[saved["global_step"] - 1]
    assert not torch.allclose(
        saved["current_model_state"]["net.0.weight"].double(), reference["net.0.weight"]
    )
    torch.testing.assert_close(saved["current_model_state"]["net.0.weight"].double(), raw["net.0.weight"])

    # The test pass scores the averaged weights the checkpoint (and so export) holds.
    trainer.test(model, dataloaders=data, ckpt_path=ckpt.best_model_path, verbose=False)
    check = Regressor().double()
    check.load_state_dict(reference)
    check.eval()
    x, y = data.dataset.tensors
    with torch.no_grad():
        expected = [
            float(nn.functional.mse_loss(check.net(x[i : i + 8].double()), y[i : i + 8].double()))
            for i in (0, 8, 16)
        ]
    assert model.test_losses == pytest.approx(expected, rel=1e-4)


def test_resume_restores_both_the_raw_weights_and_the_average(tmp_path):
    data = _data()

    def fit(root, epochs, ckpt_path=None):
        pl.seed_everything(0)
        model = Regressor()
        last = pl.callbacks.ModelCheckpoint(dirpath=root, filename="last", monitor=None)
        trainer = _trainer(root, [EMAWeights(decay=DECAY), last], max_epochs=epochs)
        trainer.fit(model, train_dataloaders=data, val_dataloaders=data, ckpt_path=ckpt_path)
        return torch.load(root / "last.ckpt", map_location="cpu", weights_only=True)

    straight = fit(tmp_path / "a", 3)
    fit(tmp_path / "b", 1)
    resumed = fit(tmp_path / "b", 3, ckpt_path=str(tmp_path / "b" / "last.ckpt"))
    assert resumed["global_step"] == straight["global_step"] == 9
    for key in ("state_dict", "current_model_state"):
        for name, tensor in straight[key].items():
            torch.testing.assert_close(resumed[key][name], tensor, msg=f"{key}.{name}")


def test_refuses_a_model_with_its_own_ema_and_bad_settings(tmp_path):
    model = Regressor()
    model.ema_net = nn.Linear(1, 1)
    trainer = _trainer(tmp_path, [EMAWeights()], max_epochs=1)
    with pytest.raises(ConfigError, match="model.ema=false"):
        trainer.fit(model, train_dataloaders=_data())
    with pytest.raises(ConfigError, match="decay"):
        EMAWeights(decay=1.0)
    with pytest.raises(ConfigError, match="warmup_power"):
        EMAWeights(warmup_power=0.0)
