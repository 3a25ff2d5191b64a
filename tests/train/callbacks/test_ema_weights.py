"""callbacks=ema: the checkpoint holds a float64-checked EMA, test after fit scores it, resume is exact."""

from __future__ import annotations

import pytest
import pytorch_lightning as pl
import torch
from torch import nn
from torch.utils.data import DataLoader, TensorDataset

from train.callbacks import EMAWeights
from train.checkpoint_io import AtomicCheckpointIO
from uavloc.errors import ConfigError

DECAY = 0.8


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


def _reference_ema(states):
    """float64 EMA of the float tensors: the first update copies, then avg = d*avg + (1-d)*w.

    (Integer buffers such as BatchNorm's step count are left out: only momentum=None reads them.)
    """
    floats = [k for k, v in states[0].items() if v.is_floating_point()]
    avg = {k: states[0][k].clone() for k in floats}
    for state in states[1:]:
        for k in floats:
            avg[k] = DECAY * avg[k] + (1 - DECAY) * state[k]
    return avg


def test_checkpoint_holds_the_ema_and_test_after_fit_scores_it(tmp_path):
    pl.seed_everything(0)
    model, recorder = Regressor(), RawRecorder()
    ckpt = pl.callbacks.ModelCheckpoint(dirpath=tmp_path / "ckpt", filename="best", monitor="val/loss")
    trainer = _trainer(tmp_path, [recorder, EMAWeights(decay=DECAY), ckpt], max_epochs=2)
    data = _data()
    trainer.fit(model, train_dataloaders=data, val_dataloaders=data)
    assert len(recorder.states) == 6
    saved = torch.load(ckpt.best_model_path, map_location="cpu", weights_only=True)
    reference = _reference_ema(recorder.states[: saved["global_step"]])
    for k, v in reference.items():
        torch.testing.assert_close(saved["state_dict"][k].double(), v, rtol=1e-5, atol=1e-6, msg=k)
    raw = recorder.states[saved["global_step"] - 1]
    assert not torch.allclose(
        saved["current_model_state"]["net.0.weight"].double(), reference["net.0.weight"]
    )
    torch.testing.assert_close(saved["current_model_state"]["net.0.weight"].double(), raw["net.0.weight"])

    # The test pass scores the averaged weights the checkpoint (and so export) holds.
    trainer.test(model, dataloaders=data, ckpt_path=ckpt.best_model_path, verbose=False)
    check = Regressor().double()
    check.load_state_dict(reference, strict=False)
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


def test_refuses_a_model_with_its_own_ema_and_a_bad_decay(tmp_path):
    model = Regressor()
    model.ema_net = nn.Linear(1, 1)
    trainer = _trainer(tmp_path, [EMAWeights()], max_epochs=1)
    with pytest.raises(ConfigError, match="model.ema=false"):
        trainer.fit(model, train_dataloaders=_data())
    with pytest.raises(ConfigError, match="decay"):
        EMAWeights(decay=1.0)
