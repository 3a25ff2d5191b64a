"""`uavloc segment` and the ONNX segmenter: a tiny exported model on a synthetic sequence and a real TUM frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from export.onnx_export import export_onnx
from models.maskrcnn_lite import MaskRCNNLite
from tests.conftest import INDOOR_CLASSES, TINY_MASKRCNN_NET, TINY_SEGMAP_NET, tiny_maskrcnn_that_detects
from uavloc.cli import main
from uavloc.errors import InputError, ModelFileError
from uavloc.geometry.camera import PinholeCamera
from uavloc.instseg.rgbd_io import Intrinsics, read_rgb, write_intrinsics
from uavloc.instseg.rle import decode
from uavloc.instseg.segmenter import InstanceSegmenter
from uavloc.segments.segmappy_io import read_segment_set

CLASSES = INDOOR_CLASSES


@pytest.fixture(scope="module")
def tiny_onnx(tmp_path_factory):
    net = tiny_maskrcnn_that_detects(box_score_thresh=0.0)
    path, _ = export_onnx(net, tmp_path_factory.mktemp("onnx") / "maskrcnn.onnx")
    return path, net


def test_segmenter_matches_pytorch(tiny_onnx, tiny_indoor_root):
    path, net = tiny_onnx
    rgb = read_rgb(tiny_indoor_root / "room000_mapping" / "rgb" / "000000.png")
    seg = InstanceSegmenter(path, score_threshold=None)
    det = seg(rgb)
    with torch.no_grad():
        want = net([torch.from_numpy(rgb).permute(2, 0, 1).float() / 255])[0]
    assert len(det) == len(want["scores"]) > 0 and seg.class_names == CLASSES
    np.testing.assert_allclose(det.scores, want["scores"].numpy(), atol=1e-4)
    np.testing.assert_array_equal(det.labels, want["labels"].numpy() - 1)
    assert det.masks.shape == (len(det), 120, 160) and det.masks.dtype == bool
    # the runtime pastes the graph's RoI masks as torchvision pastes them in PyTorch
    want_masks = want["masks"][:, 0].numpy() > 0.5
    agree = (det.masks == want_masks).mean(axis=(1, 2))
    assert want_masks.any() and agree.min() > 0.99, agree.min()
    assert det.names[0] in CLASSES


def test_segment_sequence(tiny_onnx, tiny_indoor_root, tmp_path, capsys):
    path, _ = tiny_onnx
    out = tmp_path / "out"
    rc = main(["segment", "--model", str(path), "--sequence", str(tiny_indoor_root / "room000_testing"),
               "--out", str(out), "--score-threshold", "0", "--min-points", "20", "--vis"])  # fmt: skip
    assert rc == 0
    assert "3 frames" in capsys.readouterr().out
    pred = json.loads((out / "predictions.json").read_text())
    assert pred["class_names"] == CLASSES and len(pred["frames"]) == 3
    first = pred["frames"][0]["detections"][0]
    assert decode(first["segmentation"]).shape == (120, 160)
    segs = read_segment_set(out / "segments")
    assert segs.n_segments > 0 and segs.manifest["class_names"] == CLASSES
    assert "People" not in [CLASSES[k] for k in segs.labels]  # dropped as dynamic
    assert len(list((out / "vis").glob("*.png"))) == 3


def test_segment_real_tum_frame(tiny_onnx, shared_data, tmp_path, capsys):
    path, _ = tiny_onnx
    k = tmp_path / "tum.json"
    write_intrinsics(k, Intrinsics(PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5), 5000.0))
    frames = shared_data / "rgbd_frames"
    rc = main(["segment", "--model", str(path), "--rgb", str(frames / "TUM_color.png"), "--depth",
               str(frames / "TUM_depth.png"), "--intrinsics", str(k), "--out", str(tmp_path / "o"),
               "--score-threshold", "0", "--min-points", "50", "--pose", "1,2,3,1,0,0,0"])  # fmt: skip
    assert rc == 0
    segs = read_segment_set(tmp_path / "o" / "segments")
    if segs.n_segments:  # world = camera + (1, 2, 3): depths of 0.5..10 m in front of the camera
        assert 3.4 < np.median(segs.points[:, 2]) < 13.0


def test_wrong_family_and_missing_inputs(tmp_path, capsys):
    from models.segmap import SegMapNet

    path, _ = export_onnx(SegMapNet(**TINY_SEGMAP_NET), tmp_path / "segmap.onnx")
    with pytest.raises(ModelFileError, match="'segmap' model, expected 'maskrcnn'"):
        InstanceSegmenter(path)
    rc = main(["segment", "--model", str(path), "--out", str(tmp_path / "o")])
    assert rc == 2 and "pass --sequence" in capsys.readouterr().err
    one = ["segment", "--model", str(path), "--rgb", "c.png", "--depth", "d.png", "--intrinsics", "k.json",
           "--out", str(tmp_path / "o")]  # fmt: skip
    for pose in ("1,2,3,1,0,0", "1,2,x,1,0,0,0", "1,2,3,nan,0,0,0", "1,2,3,0,0,0,0"):
        assert main([*one, "--pose", pose]) == 2, pose  # before any file is read or the model is loaded
        assert f"--pose {pose!r}: give x,y,z,qw,qx,qy,qz" in capsys.readouterr().err


def test_threshold_below_the_graphs_is_refused(tmp_path):
    net = MaskRCNNLite(class_names=CLASSES, **TINY_MASKRCNN_NET)
    net.set_inference(score_thresh=0.5)
    path, _ = export_onnx(net, tmp_path / "runtime.onnx")
    with pytest.raises(
        InputError, match=r"score_thresh 0.5, so score_threshold 0.3 .*export.inference.score_thresh=0.3"
    ):
        InstanceSegmenter(path, score_threshold=0.3)
    assert InstanceSegmenter(path, score_threshold=0.5).graph_score_threshold == 0.5
    assert InstanceSegmenter(path, score_threshold=None).score_threshold < 0


def test_resize_outside_the_graph_gives_the_in_graph_detections(tiny_onnx, shared_data):
    """A 640x480 real frame shrunk by OpenCV to the graph's 128x96 before the graph gives the
    detections of the graph's own resize: boxes in the frame's pixels, masks at its size."""
    path, _ = tiny_onnx
    rgb = read_rgb(shared_data / "rgbd_frames" / "TUM_color.png")
    outside, inside = (
        InstanceSegmenter(path, score_threshold=None),
        InstanceSegmenter(path, score_threshold=None, resize_outside=False),
    )
    assert outside.resize_outside and not inside.resize_outside
    small, factor = outside._shrunk(rgb)
    assert small.shape == (96, 128, 3) and np.allclose(factor, 5.0)
    a, b = outside(rgb), inside(rgb)
    assert len(a) == len(b) > 0 and a.masks.shape == b.masks.shape == (len(a), 480, 640)
    order_a, order_b = np.lexsort(a.boxes.T), np.lexsort(b.boxes.T)
    np.testing.assert_allclose(a.boxes[order_a], b.boxes[order_b], atol=5.0)  # one pixel of the graph's input
    np.testing.assert_allclose(np.sort(a.scores), np.sort(b.scores), atol=2e-3)
    agree = (a.masks[order_a] == b.masks[order_b]).mean()
    assert agree > 0.99, agree


def test_dynamic_int8_graph_keeps_the_detections(tiny_onnx, shared_data, tmp_path):
    """The box head with int8 weights (uavloc quantize --dynamic) gives the float graph's detections
    on the real TUM frame, within int8 error."""
    from uavloc.quantize import quantize_dynamic_model

    path, _ = tiny_onnx
    info = quantize_dynamic_model(path, tmp_path / "maskrcnn_int8.onnx")
    assert info["quantized_nodes"] >= 2  # the box head's fc6/fc7 at least
    rgb = read_rgb(shared_data / "rgbd_frames" / "TUM_color.png")
    a = InstanceSegmenter(path, score_threshold=None)(rgb)
    b = InstanceSegmenter(tmp_path / "maskrcnn_int8.onnx", score_threshold=None)(rgb)
    top_a, top_b = a.scores >= np.median(a.scores), b.scores >= np.median(a.scores)  # near-ties swap
    assert abs(int(top_a.sum()) - int(top_b.sum())) <= max(2, top_a.sum() // 10)
    close = np.abs(a.boxes[top_a][:, None] - b.boxes[None]).max(axis=2) <= 5.0  # a pixel of the 128x96 input
    same = a.labels[top_a][:, None] == b.labels[None]
    assert np.any(close & same, axis=1).mean() >= 0.9
