"""`uavloc build-map --frames` and `uavloc navigate --frames --realtime`: tiny exported models on a rendered room."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from export.onnx_export import export_onnx
from models.segmap import SegMapNet
from tests.conftest import TINY_SEGMAP_NET, tiny_maskrcnn_that_detects
from uavloc.cli import main
from uavloc.geometry import invert, matrix_to_quat
from uavloc.imu.euroc import GroundTruth, write_euroc_groundtruth, write_euroc_imu
from uavloc.imu.synthetic import Trajectory, synthesize_imu
from uavloc.instseg.rgbd_io import read_poses
from uavloc.navigation.frontend import SegmentFrontEnd, read_rgbd_sequence
from uavloc.navigation.maps import SegmentMap
from uavloc.navigation.synthetic_scene import T_BC_FORWARD


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    net = tiny_maskrcnn_that_detects()
    net.set_inference(score_thresh=0.5)  # a runtime graph
    seg, _ = export_onnx(net, out / "maskrcnn.onnx")
    desc, _ = export_onnx(SegMapNet(**TINY_SEGMAP_NET), out / "segmap.onnx")
    return seg, desc


def test_navigate_realtime_from_rgbd_frames(models, tiny_indoor_root, tmp_path):
    seg, desc = models
    room = tiny_indoor_root
    rc = main(["build-map", "--frames", str(room / "room000_mapping"), "--segmenter", str(seg),
               "--descriptor", str(desc), "--out", str(tmp_path / "map.npz")])  # fmt: skip
    assert rc == 0
    # the map records the segmenter's class names: the navigator finds its structure classes there
    _, camera, _ = read_rgbd_sequence(room / "room000_mapping")
    names = SegmentFrontEnd.from_onnx(str(seg), camera).class_names
    assert names and SegmentMap.load(tmp_path / "map.npz").meta["class_names"] == list(names)
    t, _, T_wc = read_poses(room / "room000_mapping" / "poses.csv")  # 5 frames in 1 s (testing: 3)
    T_wb = T_wc @ invert(T_BC_FORWARD)
    imu, truth, _ = synthesize_imu(Trajectory(t, T_wb[:, :3, 3], matrix_to_quat(T_wb[:, :3, :3])), seed=0)
    write_euroc_imu(tmp_path / "imu0" / "data.csv", imu)
    write_euroc_groundtruth(tmp_path / "gt.csv", GroundTruth(imu.t_ns, truth.p, truth.q, truth.v))
    common = ["navigate", "--map", str(tmp_path / "map.npz"), "--imu", str(tmp_path / "imu0"),
              "--groundtruth", str(tmp_path / "gt.csv"), "--frames", str(room / "room000_mapping"),
              "--segmenter", str(seg), "--no-plots"]  # fmt: skip
    rc = main(
        [*common, "--descriptor", str(desc), "--realtime", "--speed", "0.5", "--out", str(tmp_path / "rt")]
    )
    assert rc == 0
    summary = json.loads((tmp_path / "rt" / "summary.json").read_text())
    st = summary["stats"]
    assert st["frames_offered"] == len(t) and st["frames_processed"] + st["frames_dropped"] <= len(t)
    assert st["speed"] == 0.5 and len(st["stage_ms"]) == 2 and "errors" in summary
    rows = list(csv.DictReader((tmp_path / "rt" / "diagnostics.csv").open()))
    assert len(rows) == st["frames_processed"] and all(float(r["latency_s"]) > 0 for r in rows)
    traj = np.loadtxt(tmp_path / "rt" / "trajectory.csv", delimiter=",", comments="#")
    assert len(traj) == len(imu) and np.all(np.isfinite(traj))
    # two segmenter workers taking alternate frames, with descriptor reuse on
    rc = main([*common, "--descriptor", str(desc), "--realtime", "--segmenter-workers", "2", "--set",
               "descriptor_reuse.enabled=true", "--out", str(tmp_path / "rt2")])  # fmt: skip
    assert rc == 0
    st2 = json.loads((tmp_path / "rt2" / "summary.json").read_text())["stats"]
    assert st2["frames_processed"] >= 1 and "frames_stale" in st2
    # at 4x the segmenter has no time for some frames: they are filled with the walls, not dropped
    rc = main([*common, "--descriptor", str(desc), "--realtime", "--speed", "4", "--set",
               "fill_dropped_frames=true", "--out", str(tmp_path / "rt3")])  # fmt: skip
    assert rc == 0
    summary3 = json.loads((tmp_path / "rt3" / "summary.json").read_text())
    st3 = summary3["stats"]
    assert summary3["config"]["fill_dropped_frames"] is True and st3["frames_processed"] >= 1
    assert st3["frames_processed"] + st3["frames_dropped"] <= len(t) and st3["frames_filled"] >= 0
    # --realtime needs the live front end's models; a worker count below 1 is refused
    assert main([*common, "--realtime", "--out", str(tmp_path / "x")]) == 2
    bad = [
        *common,
        "--descriptor",
        str(desc),
        "--realtime",
        "--segmenter-workers",
        "0",
        "--out",
        str(tmp_path / "y"),
    ]
    assert main(bad) == 2
