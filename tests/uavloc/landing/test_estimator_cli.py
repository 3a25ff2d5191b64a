"""Runtime: exported LandNet -> camera/aircraft pose, `uavloc landing` end to end, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import TINY_LANDNET_NET
from uavloc.cli import main
from uavloc.errors import DataError, ModelFileError


@pytest.fixture(scope="module")
def tiny_model(tiny_landing_root, tmp_path_factory):
    """An (untrained) tiny LandNet exported for the tiny approaches' runway, and their data module."""
    import torch

    from datasets.landing.dataset import LandingDataModule
    from export.onnx_export import export_onnx
    from models.landnet import LandNet

    dm = LandingDataModule(str(tiny_landing_root), image_size=(64, 64), split_fractions=(0.34, 0.33, 0.33))
    over = {k.split(".", 1)[1]: v for k, v in dm.model_overrides().items()}
    torch.manual_seed(0)
    net = LandNet(**{**TINY_LANDNET_NET, **over})
    path, _ = export_onnx(net, tmp_path_factory.mktemp("onnx") / "landnet.onnx", dynamo=False)
    return path, dm


def test_true_outputs_give_back_poses_csv(tiny_model):
    from uavloc.landing import LandingEstimator

    path, dm = tiny_model
    ds = dm.dataset("test")
    seq = ds.seqs[0]
    est = LandingEstimator(path, seq.folder / "calibration.json")
    lab = ds.labels[0]
    res = est.from_outputs(lab["position"], lab["quaternion"])  # what a perfect network would say
    a = seq.aircraft
    assert np.allclose(res.aircraft.lat_deg, a["lat"], atol=1e-8)
    assert np.allclose(res.aircraft.alt_m, a["alt"], atol=2e-3)
    assert np.allclose(res.aircraft.pitch_deg, a["pitch"], atol=1e-4)
    # the camera is pitched down ~5.4 deg from the body (Table 2 mount, as read in approach.py)
    assert np.allclose(res.camera.pitch_deg - res.aircraft.pitch_deg, -5.37, atol=0.3)
    out = est.estimate([seq.image(i) for i in range(len(seq))])
    assert out.T_rb.shape == (len(seq), 4, 4) and np.all(np.isfinite(out.aircraft.lat_deg))


def test_cli_prints_writes_and_scores(tiny_model, tmp_path, capsys):
    path, dm = tiny_model
    seq = dm.dataset("test").seqs[0]
    out = tmp_path / "est.csv"
    rc = main(["landing", "--model", str(path), "--calib", str(seq.folder / "calibration.json"),
               str(seq.folder / "images"), "--out", str(out), "--truth", str(seq.folder / "poses.csv")])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0
    assert sum(line.startswith("0000") for line in text.splitlines()) == len(seq)
    assert "| below 200 | landnet |" in text
    rows = out.read_text().splitlines()
    assert rows[0] == "name,lat,lon,alt,roll,pitch,yaw,height_ft" and len(rows) == len(seq) + 1


def test_errors_are_one_line(tiny_model, tmp_path, capsys):
    path, dm = tiny_model
    seq = dm.dataset("test").seqs[0]
    calib = seq.folder / "calibration.json"
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not a png")
    assert main(["landing", "--model", str(path), "--calib", str(calib), str(bad)]) == 2
    assert "broken.png: unreadable image" in capsys.readouterr().err
    assert main(["land", "--model", str(path), "--calib", str(tmp_path / "none.json"), str(bad)]) == 2
    assert "none.json: no such calibration file" in capsys.readouterr().err
    wrong = json.loads(calib.read_text())
    wrong["camera_to_body"]["R_bc"] = [[2, 0, 0], [0, 1, 0], [0, 0, 1]]
    (tmp_path / "wrong.json").write_text(json.dumps(wrong))
    from uavloc.landing import read_calibration

    with pytest.raises(DataError, match="not a rotation"):
        read_calibration(tmp_path / "wrong.json")


def test_other_family_is_refused(tmp_path):
    from export.onnx_export import export_onnx
    from models.segmap import SegMapNet
    from tests.conftest import TINY_SEGMAP_NET
    from uavloc.landing import LandingEstimator

    p, _ = export_onnx(SegMapNet(**TINY_SEGMAP_NET), tmp_path / "segmap.onnx", dynamo=False)
    with pytest.raises(ModelFileError, match="'segmap' model, expected 'landnet'"):
        LandingEstimator(p, "unused.json")
