"""Runtime detector: numpy NMS vs torchvision, letterbox, MOT I/O, tiling, ONNX parity with PyTorch, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torchvision

from tests.conftest import REPO_ROOT, run_module
from uavloc.detect import (
    Detections,
    Detector,
    TileConfig,
    batched_nms,
    box_iou,
    decode,
    nms,
    read_mot,
    tile_origins,
    write_mot,
)
from uavloc.detect.preprocess import letterbox
from uavloc.errors import InputError, ModelFileError


def _random_boxes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(2, 30, (n, 2))], 1).astype(np.float32)
    return boxes, rng.random(n).astype(np.float32), rng.integers(0, 3, n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nms_matches_torchvision(seed):
    boxes, scores, classes = _random_boxes(300, seed)
    want = torchvision.ops.nms(torch.from_numpy(boxes), torch.from_numpy(scores), 0.5).numpy()
    assert np.array_equal(nms(boxes, scores, 0.5), want)
    want_b = torchvision.ops.batched_nms(
        torch.from_numpy(boxes), torch.from_numpy(scores), torch.from_numpy(classes), 0.45
    )
    assert np.array_equal(batched_nms(boxes, scores, classes, 0.45), want_b.numpy())
    assert np.allclose(
        box_iou(boxes[:20], boxes[20:50]),
        torchvision.ops.box_iou(torch.from_numpy(boxes[:20]), torch.from_numpy(boxes[20:50])).numpy(),
        atol=1e-6,
    )
    assert len(nms(boxes, scores, 0.5, max_keep=5)) == 5 and len(nms(np.zeros((0, 4)), np.zeros(0), 0.5)) == 0


def test_detections_type_conventions():
    d = Detections([[10, 20, 14, 30]], [0.9], [1], ("drone", "bird"))
    assert d.boxes_xywh.tolist() == [[10, 20, 4, 10]] and d.names() == ["bird"]
    assert d.centers_px().tolist() == [[11.5, 24.5]]  # pixel-centre convention: centre - 0.5
    assert len(d.filter(min_score=0.95)) == 0 and len(Detections.concatenate([d, d])) == 2
    with pytest.raises(InputError, match="must agree"):
        Detections([[0, 0, 1, 1]], [0.5, 0.6], [0])


def test_letterbox_maps_boxes_back_exactly():
    image = np.zeros((50, 100, 3), np.uint8)
    padded, lb = letterbox(image, 64)
    assert padded.shape == (64, 64, 3) and lb.scale == pytest.approx(0.64) and lb.pad_y == 16
    boxes = np.array([[10, 5, 40, 45]], np.float32)
    inside = boxes * lb.scale + np.array([lb.pad_x, lb.pad_y] * 2)
    assert np.allclose(lb.boxes_to_image(inside), boxes, atol=1e-4)
    _, auto = letterbox(image, 64, stride=32, auto=True)
    assert auto.input_hw == (32, 64)


def test_mot_round_trip_and_the_motchallenge_layout(tmp_path):
    d = Detections([[1.5, 2, 11.5, 22], [5, 5, 8, 9]], [0.9, 0.3], [0, 2])
    path = write_mot(tmp_path / "dets.txt", [(1, d), (3, d[:1])])
    lines = path.read_text().splitlines()
    assert lines[0] == "1,-1,1.50,2.00,10.00,20.00,0.9000,0,-1" and len(lines) == 3
    table = read_mot(path)
    assert table.frames.tolist() == [1, 1, 3] and np.allclose(table.frame(1).boxes_xyxy, d.boxes_xyxy)
    assert table.frame(1).classes.tolist() == [0, 2] and list(table.by_frame()) == [1, 3]
    det10 = tmp_path / "det.txt"
    det10.write_text("1,-1,10,20,5,6,0.8,-1,-1,-1\n2,-1,1,2,3,4,0.5,-1,-1,-1\n")
    t10 = read_mot(det10)
    assert len(t10) == 2 and t10.classes.tolist() == [-1, -1] and t10.boxes_xywh[0].tolist() == [10, 20, 5, 6]


def test_tiles_cover_the_frame_with_the_asked_overlap():
    origins = tile_origins(300, 500, TileConfig(size=128, overlap=0.25))
    assert origins[:, 0].max() + 128 == 500 and origins[:, 1].max() + 128 == 300
    xs = np.unique(origins[:, 0])
    assert np.all(np.diff(xs)[:-1] == 96) and np.all(np.diff(xs) <= 96)
    assert tile_origins(100, 100, TileConfig(size=128)).tolist() == [[0, 0]]
    with pytest.raises(InputError):
        TileConfig(size=64, overlap=1.0)


def test_runtime_matches_pytorch_decode_and_nms(tiny_yolo_onnx):
    path, net = tiny_yolo_onnx
    det = Detector(path, conf_threshold=0.2, iou_threshold=0.5)
    assert det.class_names == ("drone", "bird", "airplane") and det.image_size == 64
    image = (np.random.default_rng(0).random((48, 80, 3)) * 255).astype(np.uint8)
    got = det.detect(image)
    assert len(got) > 0
    padded, lb = letterbox(image, 64)
    x = torch.from_numpy(padded.transpose(2, 0, 1)[None].astype(np.float32) / 255)
    with torch.no_grad():
        boxes, scores = net.predict(net(x))
    s, c = scores[0].max(1)
    keep = s >= 0.2
    kept = torchvision.ops.batched_nms(boxes[0][keep], s[keep], c[keep], 0.5)
    want = lb.boxes_to_image(boxes[0][keep][kept].numpy())
    assert np.allclose(got.boxes_xyxy, want, atol=1e-2) and np.array_equal(got.classes, c[keep][kept].numpy())
    assert np.allclose(got.scores, s[keep][kept].numpy(), atol=1e-4)
    batch = det.detect_batch([image, image[:, ::-1].copy()])
    assert len(batch) == 2 and np.allclose(batch[0].boxes_xyxy, got.boxes_xyxy, atol=1e-3)


def test_multi_label_decode_keeps_every_class_above_the_threshold_like_torchvision():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 60, (200, 2)).astype(np.float32)
    boxes = np.concatenate([xy, xy + rng.uniform(2, 12, (200, 2)).astype(np.float32)], 1)
    scores = rng.uniform(0, 0.6, (200, 3)).astype(np.float32)
    b, s, c = decode(boxes, scores, 0.3, 0.5, max_detections=1000, multi_label=True)
    # Reference: every (anchor, class) pair over the threshold, torchvision's class-aware NMS.
    anchor, cls = np.nonzero(scores >= 0.3)
    kept = torchvision.ops.batched_nms(
        torch.from_numpy(boxes[anchor]), torch.from_numpy(scores[anchor, cls]), torch.from_numpy(cls), 0.5
    ).numpy()
    assert np.allclose(s, scores[anchor, cls][kept]) and np.array_equal(c, cls[kept])
    assert np.allclose(b, boxes[anchor][kept])
    # More boxes than one class per anchor: an anchor over the threshold in two classes appears twice.
    single = decode(boxes, scores, 0.3, 0.5, max_detections=1000)
    assert len(s) > len(single[1]) and (np.sum(scores >= 0.3, 1) > 1).any()
    # The candidate cap keeps the highest scores.
    capped = decode(boxes, scores, 0.3, 0.5, max_detections=1000, max_candidates=10, multi_label=True)
    assert capped[1].min() >= np.sort(scores[anchor, cls])[-10] - 1e-7


def test_tiled_inference_finds_boxes_in_frame_coordinates(tiny_yolo_onnx):
    path, _ = tiny_yolo_onnx
    image = (np.random.default_rng(1).random((150, 200, 3)) * 255).astype(np.uint8)
    tiled = Detector(
        path, conf_threshold=0.3, tiles=TileConfig(size=64, overlap=0.2, full_frame=False)
    ).detect(image)
    assert len(tiled) > 0
    assert np.all(tiled.boxes_xyxy[:, [0, 2]] <= 200) and np.all(tiled.boxes_xyxy[:, [1, 3]] <= 150)
    # One tile's own detections, shifted by its origin, are among the merged ones (or suppressed by better ones).
    plain = Detector(path, conf_threshold=0.3)
    tile = plain.detect(np.ascontiguousarray(image[0:64, 0:64]))
    if len(tile):
        iou = box_iou(tile.boxes_xyxy[:1], tiled.boxes_xyxy)
        assert iou.max() > 0.3


def test_bad_inputs_are_one_line_errors(tiny_yolo_onnx, tmp_path):
    path, _ = tiny_yolo_onnx
    det = Detector(path)
    with pytest.raises(InputError, match="RGB uint8"):
        det.detect(np.zeros((10, 10), np.uint8))
    with pytest.raises(ModelFileError, match="no such model file"):
        Detector(tmp_path / "missing.onnx")
    bogus = tmp_path / "bogus.onnx"
    bogus.write_bytes(b"not onnx")
    with pytest.raises(ModelFileError):
        Detector(bogus)
    for bad, message in (
        ({"conf_threshold": 25}, r"conf_threshold=25: must be in \[0, 1\)"),
        ({"iou_threshold": 0.0}, r"iou_threshold=0.0: must be in \(0, 1\]"),
        ({"max_detections": 0}, "max_detections=0: must be >= 1"),
    ):
        with pytest.raises(InputError, match=message):
            Detector(path, **bad)


def test_cli_writes_mot_and_an_annotated_video(tiny_yolo_onnx, tmp_path, shared_data):
    import cv2

    path, _ = tiny_yolo_onnx
    video = shared_data / "halmstad" / "videos" / "IR_DRONE_001.mp4"
    out, annotated = tmp_path / "dets.txt", tmp_path / "annotated.mp4"
    result = run_module(
        "uavloc", "detect", str(video), "--model", str(path), "--out", str(out), "--video", str(annotated),
        "--conf", "0.3", "--max-frames", "5", "--tile", "160",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    table = read_mot(out)
    assert set(table.frames.tolist()) <= {1, 2, 3, 4, 5} and len(table) > 0
    capture = cv2.VideoCapture(str(annotated))
    assert (
        int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 5 and int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)) == 320
    )
    capture.release()
    missing = run_module(
        "uavloc", "detect", str(tmp_path / "none.mp4"), "--model", str(path), "--out", str(out)
    )
    assert (
        missing.returncode == 2 and missing.stderr.count("\n") == 1 and "no such video file" in missing.stderr
    )
    assert REPO_ROOT.is_dir()


def test_a_model_of_another_family_is_refused(tiny_yolo_onnx, tmp_path):
    import onnx

    path, _ = tiny_yolo_onnx
    proto = onnx.load(str(path))
    for prop in proto.metadata_props:
        if prop.key == "uavloc.family":
            prop.value = "segmap"
    other = tmp_path / "segmap.onnx"
    onnx.save(proto, str(other))
    with pytest.raises(ModelFileError, match="'segmap' model, expected 'yolo'"):
        Detector(other)
