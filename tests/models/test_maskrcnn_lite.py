"""Mask R-CNN-lite: builds offline on every backbone, trains a step, exports with dynamic size + empty outputs."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
import torch

from export.onnx_export import export_onnx
from models import create_model
from models.maskrcnn_lite import MaskRCNNLite, detection_parity
from tests.conftest import TINY_MASKRCNN_NET
from uavloc.model import read_metadata

TINY = dict(class_names=["box", "table", "person"], **TINY_MASKRCNN_NET)


def _target(h: int, w: int) -> dict[str, torch.Tensor]:
    masks = torch.zeros(2, h, w, dtype=torch.uint8)
    masks[0, 10:40, 5:30] = 1
    masks[1, 20:60, 40:90] = 1
    return {
        "boxes": torch.tensor([[5.0, 10.0, 30.0, 40.0], [40.0, 20.0, 90.0, 60.0]]),
        "labels": torch.tensor([1, 3]),
        "masks": masks,
    }


@pytest.mark.parametrize("backbone", ["mobilenet_v3_large_fpn", "mobileone_s0_fpn"])
def test_train_step_and_eval_outputs(backbone):
    torch.manual_seed(0)
    net = create_model("maskrcnn_lite", backbone=backbone, **TINY)
    assert isinstance(net, MaskRCNNLite) and net.n_classes == 3
    net.train()
    losses = net([torch.rand(3, 72, 96)], [_target(72, 96)])
    assert {"loss_classifier", "loss_box_reg", "loss_mask", "loss_objectness", "loss_rpn_box_reg"} <= set(
        losses
    )
    total = sum(losses.values())
    assert torch.isfinite(total)
    total.backward()
    grads = [p.grad for p in net.parameters() if p.requires_grad]
    assert any(g is not None and g.abs().sum() > 0 for g in grads)
    net.eval()
    with torch.no_grad():
        out = net([torch.rand(3, 70, 90)])[0]
    assert out["masks"].shape[1:] == (1, 70, 90) and len(out["boxes"]) <= 8


def test_mobileone_p2_level_adds_the_stride_4_map():
    image = torch.rand(1, 3, 64, 96)
    strides = {}
    for first in (8, 4):
        net = MaskRCNNLite(backbone="mobileone_s0_fpn", fpn_min_stride=first, **TINY).eval()
        with torch.no_grad():
            maps = net.detector.backbone(image)
        strides[first] = [64 // f.shape[-2] for f in maps.values()]
    assert strides[8] == [8, 16, 32, 64] and strides[4] == [4, 8, 16, 32, 64]  # + the max-pool level
    larger = MaskRCNNLite(backbone="mobileone_s1_fpn", **TINY).eval()  # timm's next size, same FPN
    with torch.no_grad():
        maps = larger.detector.backbone(image)
    assert [64 // f.shape[-2] for f in maps.values()] == [4, 8, 16, 32, 64]
    small = MaskRCNNLite(backbone="mobileone_s0_fpn", **TINY)
    wide, narrow = larger.detector.backbone.body.feature_info, small.detector.backbone.body.feature_info
    assert all(a > b for a, b in zip(wide.channels(), narrow.channels()))
    with pytest.raises(ValueError, match="fpn_min_stride"):
        MaskRCNNLite(backbone="mobileone_s0_fpn", fpn_min_stride=2, **TINY)


def test_weights_files_are_local_and_partial(tmp_path):
    net = MaskRCNNLite(**TINY)
    path = tmp_path / "w.pth"
    torch.save(net.state_dict(), path)
    other = MaskRCNNLite(**{**TINY, "class_names": ["a", "b"]}, weights_path=str(path))
    # the predictor shapes differ (3 vs 2 classes) and are skipped; the backbone is loaded
    ours, theirs = net.detector.backbone.body.state_dict(), other.detector.backbone.body.state_dict()
    first_conv = next(k for k, v in ours.items() if v.ndim == 4)
    assert torch.equal(ours[first_conv], theirs[first_conv])
    assert not torch.equal(  # and it is a load, not a coincidence of seeds
        ours[first_conv], MaskRCNNLite(**TINY).detector.backbone.body.state_dict()[first_conv]
    )
    with pytest.raises(FileNotFoundError, match="weights file not found"):
        MaskRCNNLite(**TINY, weights_path=str(tmp_path / "missing.pth"))
    with pytest.raises(ValueError, match="backbone"):
        MaskRCNNLite(**{**TINY, "backbone": "vgg"})


@pytest.mark.parametrize(
    "backbone, export_masks, separable, head_norm",
    [
        ("mobilenet_v3_large_fpn", "image", False, "none"),
        ("mobileone_s0_fpn", "image", False, "none"),
        ("mobileone_s0_fpn", "roi", True, "none"),
        ("mobileone_s0_fpn", "roi", False, "batchnorm"),
    ],
)
def test_export_dynamic_size_and_empty_outputs(tmp_path, backbone, export_masks, separable, head_norm):
    torch.manual_seed(0)
    net = MaskRCNNLite(backbone=backbone, box_score_thresh=0.0, export_masks=export_masks,
                       separable_convs=separable, head_norm=head_norm, **TINY)  # fmt: skip
    if separable:  # depthwise 3x3 in the FPN outputs and the RPN conv
        assert net.detector.backbone.fpn.layer_blocks[0][0].groups == TINY["fpn_channels"]
        assert net.detector.rpn.head.conv[0][0].groups == TINY["fpn_channels"]
    if head_norm == "batchnorm":  # trained BN after every FPN, RPN and mask-head conv
        d = net.detector
        for module in (d.backbone.fpn, d.rpn.head.conv, d.roi_heads.mask_head):
            convs = [m for m in module.modules() if isinstance(m, torch.nn.Conv2d)]
            norms = [m for m in module.modules() if isinstance(m, torch.nn.BatchNorm2d)]
            assert len(norms) == len(convs) > 0
        net.train()  # learn some non-trivial running statistics, so the folded graph is tested
        with torch.no_grad():
            net([torch.rand(3, 72, 96)], [_target(72, 96)])
        net.eval()
    # untrained regressors may push every box off the image; zeroed, boxes are anchors (non-empty)
    for layer in (net.detector.rpn.head.bbox_pred, net.detector.roi_heads.box_predictor.bbox_pred):
        torch.nn.init.zeros_(layer.weight)
        torch.nn.init.zeros_(layer.bias)
    path, meta = export_onnx(net, tmp_path / "m.onnx")
    assert meta.family == "maskrcnn" and meta.class_names == ["box", "table", "person"]
    # untrained tiny nets score all their boxes alike: tied detections are not compared (see below)
    assert meta.parity["passed"], meta.parity
    assert read_metadata(path).preprocessing["label_offset"] == 1
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for h, w in [(64, 80), (100, 60)]:
        image = torch.rand(1, 3, h, w)
        boxes, labels, scores, masks = session.run(None, {"image": image.numpy()})
        m = net.mask_size
        assert masks.shape[1:] == ((1, h, w) if export_masks == "image" else (1, m, m))
        assert boxes.shape == (len(scores), 4) and len(scores) > 0
        with torch.no_grad():
            want = [t.numpy() for t in net.export_module()(image)]
            pasted = net([image[0]])[0]  # torchvision's own eval output: boxes in input pixels
        assert detection_parity(want, [boxes, labels, scores, masks])["passed"]
        np.testing.assert_allclose(want[0], pasted["boxes"].numpy(), atol=1e-3)


def test_head_norm_option_is_checked():
    with pytest.raises(ValueError, match="head_norm"):
        MaskRCNNLite(**TINY, head_norm="groupnorm")
    with pytest.raises(ValueError, match="together"):
        MaskRCNNLite(**TINY, head_norm="batchnorm", separable_convs=True)


def test_export_masks_option_is_checked():
    with pytest.raises(ValueError, match="export_masks"):
        MaskRCNNLite(**TINY, export_masks="full")


def test_export_empty_outputs(tmp_path):
    # a score threshold no detection reaches: the graph returns zero-length outputs, not an error
    empty = MaskRCNNLite(box_score_thresh=0.999, **TINY)
    path, meta = export_onnx(empty, tmp_path / "empty.onnx")
    boxes, labels, scores, masks = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        None, {"image": np.random.default_rng(0).random((1, 3, 60, 70), dtype=np.float32)}
    )
    m = empty.mask_size
    assert boxes.shape == (0, 4) and labels.shape == (0,) and masks.shape == (0, 1, m, m)


def test_detection_parity_detects_a_moved_box():
    boxes = np.array([[0.0, 0.0, 10.0, 10.0]])
    masks = np.zeros((1, 1, 12, 12), np.float32)
    masks[0, 0, :10, :10] = 1
    want = [boxes, np.array([1]), np.array([0.9]), masks]
    assert detection_parity(want, want)["passed"]
    moved = [boxes + 3, np.array([1]), np.array([0.9]), np.roll(masks, 3, axis=(2, 3))]
    assert not detection_parity(want, moved)["passed"]
    wrong_label = [boxes, np.array([2]), np.array([0.9]), masks]
    assert not detection_parity(want, wrong_label)["passed"]
    # two detections with one score: their order (and which survives a top-k cut) is arbitrary
    tied = [np.array([[0.0, 0, 10, 10], [20, 20, 30, 30]]), np.array([1, 1]), np.array([0.5, 0.5]),
            np.zeros((2, 1, 32, 32), np.float32)]  # fmt: skip
    other = [tied[0][::-1][:1], tied[1][:1], tied[2][:1], tied[3][:1]]
    stats = detection_parity(tied, other)
    assert stats["passed"] and stats["n_torch"] == 0
    distinct = [tied[0], tied[1], np.array([0.6, 0.5]), tied[3]]
    assert not detection_parity(distinct, [tied[0][1:], tied[1][1:], np.array([0.5]), tied[3][1:]])["passed"]


def test_detection_parity_compares_soft_masks():
    # a weak model's masks hover near 0.5: a 1e-3 difference flips every pixel of the binary mask,
    # which is not an export error; the soft IoU of the probabilities is 0.996
    boxes = np.array([[0.0, 0.0, 10.0, 10.0]])
    checker = (np.indices((12, 12)).sum(axis=0) % 2 * 2 - 1).astype(np.float32)
    near_half = lambda sign: (0.5 + sign * 1e-3 * checker)[None, None]  # noqa: E731
    want = [boxes, np.array([1]), np.array([0.9]), near_half(1)]
    got = [boxes, np.array([1]), np.array([0.9]), near_half(-1)]
    assert ((want[3] > 0.5) != (got[3] > 0.5)).all()
    assert detection_parity(want, got)["passed"]
    empty = [boxes, np.array([1]), np.array([0.9]), np.zeros_like(want[3])]
    assert not detection_parity(want, empty)["passed"]


def test_set_inference_bakes_test_time_settings_into_the_graph(tmp_path):
    torch.manual_seed(0)
    net = MaskRCNNLite(box_score_thresh=0.0, **{**TINY, "box_detections_per_img": 100})
    for layer in (net.detector.rpn.head.bbox_pred, net.detector.roi_heads.box_predictor.bbox_pred):
        torch.nn.init.zeros_(layer.weight)
        torch.nn.init.zeros_(layer.bias)
    cls = net.detector.roi_heads.box_predictor.cls_score  # every box scores softmax(0, 1, 2, 3) per class
    torch.nn.init.zeros_(cls.weight)
    cls.bias.data = torch.arange(4.0)
    image = np.random.default_rng(1).random((1, 3, 90, 120), dtype=np.float32)
    path, _ = export_onnx(net, tmp_path / "all.onnx")
    scores = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"image": image})[
        2
    ]
    assert set(np.round(scores.astype(float), 2)) == {0.09, 0.24, 0.64}
    cut = 0.2  # drops the 0.09 detections
    boxes, labels, all_scores = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(
        None, {"image": image}
    )[:3]
    net.set_inference(score_thresh=cut)  # alone: the same detections as the full graph's above the cut
    cut_path, _ = export_onnx(net, tmp_path / "cut.onnx")
    got_boxes, got_labels, _ = ort.InferenceSession(str(cut_path), providers=["CPUExecutionProvider"]).run(
        None, {"image": image}
    )[:3]
    keep = all_scores > cut
    want = sorted(zip(labels[keep].tolist(), np.round(boxes[keep], 3).tolist()))
    assert keep.sum() < len(all_scores) and want == sorted(
        zip(got_labels.tolist(), np.round(got_boxes, 3).tolist())
    )
    net.set_inference(
        score_thresh=cut,
        detections_per_img=5,
        rpn_post_nms_top_n=12,
        min_size=80,
        max_size=100,
        rpn_nms_thresh=0.5,
    )
    assert net.detector.transform.min_size == (80,) and net.detector.transform.max_size == 100
    assert net.detector.rpn.nms_thresh == 0.5
    assert net.detector.rpn.post_nms_top_n() == 12  # eval mode
    path, meta = export_onnx(net, tmp_path / "runtime.onnx")
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"image": image})[2]
    assert 0 < len(got) <= 5 and got.min() > cut
    prep = read_metadata(path).preprocessing
    assert prep["score_thresh"] == pytest.approx(cut) and prep["detections_per_img"] == 5
    assert prep["rpn_post_nms_top_n"] == 12 and prep["min_size"] == 80 and prep["max_size"] == 100
    assert prep["rpn_nms_thresh"] == 0.5
    for bad in ({"score_thresh": 1.0}, {"detections_per_img": 0}, {"min_size": -3}, {"rpn_nms_thresh": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            net.set_inference(**bad)
