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


def test_a_video_is_read_a_batch_at_a_time(tiny_model, tmp_path, capsys, monkeypatch):
    """An mp4 of the frames gives the same poses as the image folder; frames are drawn only as needed."""
    import cv2

    from uavloc.landing import cli as landing_cli

    path, dm = tiny_model
    seq = dm.dataset("test").seqs[0]
    calib = str(seq.folder / "calibration.json")
    images = sorted((seq.folder / "images").iterdir())
    video = tmp_path / "approach.avi"  # MJPG at top quality: lossy, so poses agree to a tolerance only
    h, w = cv2.imread(str(images[0])).shape[:2]
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    for f in images:
        writer.write(cv2.imread(str(f)))
    writer.release()

    drawn, largest = [0], [0]
    real_frames, real_chunks = landing_cli.iter_frames, landing_cli.chunks

    def counting_frames(inputs):
        for item in real_frames(inputs):
            drawn[0] += 1
            yield item

    def watched_chunks(items, size):
        for chunk in real_chunks(items, size):
            largest[0] = max(largest[0], drawn[0])  # frames read when a batch is run
            yield chunk
            assert drawn[0] == largest[0]  # nothing read ahead while the batch runs

    monkeypatch.setattr(landing_cli, "iter_frames", counting_frames)
    monkeypatch.setattr(landing_cli, "chunks", watched_chunks)
    a, b = tmp_path / "video.csv", tmp_path / "folder.csv"
    assert main(["landing", "--model", str(path), "--calib", calib, str(video), "--out", str(a), "--batch-size", "2", "--quiet"]) == 0  # fmt: skip
    assert drawn[0] == len(images) > 2
    assert main(["landing", "--model", str(path), "--calib", calib, str(seq.folder / "images"), "--out", str(b), "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    rows_a = [r.split(",") for r in a.read_text().splitlines()[1:]]
    rows_b = [r.split(",") for r in b.read_text().splitlines()[1:]]
    assert [r[0] for r in rows_a] == [f"approach:{k}" for k in range(1, len(images) + 1)]
    va = np.array([[float(x) for x in r[1:]] for r in rows_a])
    vb = np.array([[float(x) for x in r[1:]] for r in rows_b])
    assert va.shape == vb.shape and np.all(np.isfinite(va))
    assert np.allclose(va, vb, rtol=0, atol=5.0)  # metres/degrees of an untrained net on JPEG-coded frames


def test_truth_of_other_frames_is_refused(tiny_model, tmp_path, capsys):
    path, dm = tiny_model
    seq = dm.dataset("test").seqs[0]
    truth = seq.folder / "poses.csv"
    short = tmp_path / "short.csv"
    short.write_text("\n".join(truth.read_text().splitlines()[:-1]) + "\n")
    argv = [
        "landing",
        "--model",
        str(path),
        "--calib",
        str(seq.folder / "calibration.json"),
        str(seq.folder / "images"),
    ]
    assert main([*argv, "--truth", str(short), "--quiet"]) == 2
    assert f"rows for {len(seq)} frames" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("name,lat,lon\nx,1,2\n")
    assert main([*argv, "--truth", str(bad)]) == 2
    err = capsys.readouterr()
    assert "needs columns lat,lon,alt,roll,pitch,yaw" in err.err
    assert "0000" not in err.out  # checked before any frame is run
    lines = truth.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[2].split(",")
    row[header.index("alt")] = "nan"
    (tmp_path / "nan.csv").write_text("\n".join([*lines[:2], ",".join(row), *lines[3:]]) + "\n")
    assert main([*argv, "--truth", str(tmp_path / "nan.csv")]) == 2
    assert "nan.csv: line 3 has a NaN/inf pose" in capsys.readouterr().err


def test_errors_are_one_line(tiny_model, tmp_path, capsys):
    path, dm = tiny_model
    seq = dm.dataset("test").seqs[0]
    calib = seq.folder / "calibration.json"
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not a png")
    assert main(["landing", "--model", str(path), "--calib", str(calib), str(bad)]) == 2
    assert "broken.png: not a readable image" in capsys.readouterr().err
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
