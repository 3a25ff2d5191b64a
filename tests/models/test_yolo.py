"""YOLO detector: published YOLOv8 sizes, head decoding, IoU/CIoU against torchvision, TAL, losses, learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchvision.ops import box_iou, complete_box_iou

from models.registry import create_model
from models.yolo import YoloDetector
from models.yolo_assign import TaskAlignedAssigner, bbox_iou, normalized_wasserstein
from models.yolo_blocks import bbox2dist, dist2bbox, make_anchors
from models.yolo_loss import YoloLoss, dfl_loss


@pytest.fixture(autouse=True)
def one_thread():
    # Small convolutions run much faster on one thread than on contended cores.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def tiny(**kw) -> YoloDetector:
    args = dict(n_classes=3, scale="n", width_multiple=0.125, image_size=64)
    args.update(kw)
    return YoloDetector(**args)


@pytest.mark.parametrize(("scale", "published"), [("n", 3_157_200), ("s", 11_166_560), ("m", 25_902_640)])
def test_parameter_counts_match_the_published_yolov8_models(scale, published):
    # Ultralytics counts the DFL's fixed 1x1 conv (16 weights) as parameters; ours is a buffer.
    net = YoloDetector(n_classes=80, scale=scale)
    assert sum(p.numel() for p in net.parameters()) + 16 == published


@pytest.mark.parametrize("p2", [False, True])
def test_output_levels_strides_and_decoded_shapes(p2):
    net = tiny(p2=p2).eval()
    x = torch.rand(2, 3, 64, 96)
    maps = net(x)
    strides = (4, 8, 16, 32) if p2 else (8, 16, 32)
    assert net.strides == strides
    assert [m.shape[2:] for m in maps] == [(64 // s, 96 // s) for s in strides]
    assert all(m.shape[1] == 4 * 16 + 3 for m in maps)
    boxes, scores = net.predict(maps)
    n = sum((64 // s) * (96 // s) for s in strides)
    assert boxes.shape == (2, n, 4) and scores.shape == (2, n, 3)
    assert torch.all(boxes[..., 2:] >= boxes[..., :2]) and torch.all((scores >= 0) & (scores <= 1))
    assert create_model("yolo", n_classes=2, width_multiple=0.125, image_size=64).n_classes == 2


def test_predict_decodes_the_dfl_expectation_around_each_anchor():
    net = tiny().eval()
    maps = net(torch.rand(1, 3, 64, 64))
    boxes, _ = net.predict(maps)
    box, _, anchors, strides = net.split(maps)
    # Independent float64 decode: softmax over 16 bins, expected bin, distances times stride.
    bins = box.double().view(1, -1, 4, 16).softmax(-1)
    dist = (bins * torch.arange(16, dtype=torch.float64)).sum(-1)
    a = anchors.double()
    want = torch.cat([a - dist[0, :, :2], a + dist[0, :, 2:]], 1) * strides.double()
    assert torch.allclose(boxes[0].double(), want, atol=1e-4)
    # Anchor points are the cell centres of every level, strides per anchor.
    pts, st = make_anchors([(2, 3)], (8,), torch.device("cpu"), torch.float32)
    assert pts.tolist() == [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 1.5], [1.5, 1.5], [2.5, 1.5]]
    assert st.view(-1).tolist() == [8.0] * 6


def test_dist_bbox_round_trip():
    g = torch.Generator().manual_seed(0)
    pts = torch.rand(50, 2, generator=g) * 20
    dist = torch.rand(50, 4, generator=g) * 10
    assert torch.allclose(bbox2dist(pts, dist2bbox(dist, pts), 16), dist, atol=1e-5)


def test_iou_and_ciou_match_torchvision():
    g = torch.Generator().manual_seed(1)
    xy = torch.rand(40, 2, generator=g) * 50
    a = torch.cat([xy, xy + 1 + torch.rand(40, 2, generator=g) * 20], 1)
    xy = torch.rand(40, 2, generator=g) * 50
    b = torch.cat([xy, xy + 1 + torch.rand(40, 2, generator=g) * 20], 1)
    assert torch.allclose(bbox_iou(a[:, None], b[None]), box_iou(a, b), atol=1e-5)
    assert torch.allclose(bbox_iou(a[:, None], b[None], ciou=True), complete_box_iou(a, b), atol=1e-4)


def test_normalized_wasserstein_matches_the_gaussian_w2_of_scipy():
    from scipy.linalg import sqrtm

    g = torch.Generator().manual_seed(0)
    xy = torch.rand(20, 2, 2, generator=g, dtype=torch.float64) * 30
    boxes = torch.cat([xy, xy + 1 + torch.rand(20, 2, 2, generator=g, dtype=torch.float64) * 20], -1)
    got = normalized_wasserstein(boxes[:, 0], boxes[:, 1], constant=12.8)
    for (a, b), nwd in zip(boxes.numpy(), got.numpy()):
        # General 2-Wasserstein distance of two Gaussians (mean, covariance), float64 + scipy.
        m1, m2 = (a[:2] + a[2:]) / 2, (b[:2] + b[2:]) / 2
        s1, s2 = np.diag(((a[2:] - a[:2]) / 2) ** 2), np.diag(((b[2:] - b[:2]) / 2) ** 2)
        root = sqrtm(s2)
        w2 = np.sum((m1 - m2) ** 2) + np.trace(s1 + s2 - 2 * np.real(sqrtm(root @ s1 @ root)))
        assert nwd == pytest.approx(np.exp(-np.sqrt(w2) / 12.8), abs=1e-9)
    # It stays informative where IoU is 0: two disjoint 4 px boxes, 2 px and 6 px apart.
    near, far = torch.tensor([[6.0, 0, 10, 4]]), torch.tensor([[10.0, 0, 14, 4]])
    origin = torch.tensor([[0.0, 0, 4, 4]])
    assert bbox_iou(origin, near).item() == bbox_iou(origin, far).item() == 0
    assert normalized_wasserstein(origin, near, 12.8) > normalized_wasserstein(origin, far, 12.8) > 0


def test_nwd_ratio_blends_the_box_term_and_is_validated():
    torch.manual_seed(0)
    net = tiny(n_classes=2)
    images = torch.rand(2, 3, 64, 64)
    targets = torch.tensor([[0, 0, 30, 20, 40, 28], [1, 1, 10, 40, 14, 46]], dtype=torch.float32)
    maps = net(images)
    parts = {r: YoloLoss(center_radius=1.0, nwd_ratio=r)(net, maps, targets)[1] for r in (0.0, 0.5, 1.0)}
    # Same assignment, so the class and DFL terms agree and the box term is linear in the ratio.
    assert parts[0.0]["loss_cls"] == parts[1.0]["loss_cls"]
    assert parts[0.0]["loss_dfl"] == parts[1.0]["loss_dfl"]
    mid = (parts[0.0]["loss_box"] + parts[1.0]["loss_box"]) / 2
    assert parts[0.5]["loss_box"] == pytest.approx(float(mid), rel=1e-5)
    assert parts[1.0]["loss_box"] != pytest.approx(float(parts[0.0]["loss_box"]), rel=1e-3)
    with pytest.raises(ValueError, match="nwd_ratio"):
        YoloLoss(nwd_ratio=1.5)
    with pytest.raises(ValueError, match="nwd_constant"):
        YoloLoss(nwd_ratio=0.5, nwd_constant=0)


def test_dfl_loss_is_the_interpolated_cross_entropy():
    g = torch.Generator().manual_seed(2)
    logits = torch.randn(5, 4, 16, generator=g)
    target = torch.rand(5, 4, generator=g) * 14.9
    got = dfl_loss(logits, target)
    logp = logits.double().log_softmax(-1)
    lo = target.floor().long()
    wl = lo + 1 - target.double()
    want = -(
        logp.gather(-1, lo[..., None])[..., 0] * wl + logp.gather(-1, (lo + 1)[..., None])[..., 0] * (1 - wl)
    )
    assert torch.allclose(got[:, 0].double(), want.mean(-1), atol=1e-5)


def test_task_aligned_assigner_picks_topk_inside_the_box_and_the_centre_radius_rescues_tiny_boxes():
    pts, strides = make_anchors([(8, 8)], (8,), torch.device("cpu"), torch.float32)
    pts = pts * 8  # pixels
    a = len(pts)
    scores = torch.full((1, a, 2), 0.5)
    # Predicted boxes: 16 px squares centred on each anchor.
    pred = torch.cat([pts - 8, pts + 8], 1)[None]
    gt = torch.tensor([[[10.0, 10.0, 40.0, 40.0]]])
    labels = torch.tensor([[[1]]])
    mask = torch.ones(1, 1, 1, dtype=torch.bool)
    assigner = TaskAlignedAssigner(topk=3)
    t_labels, t_boxes, t_scores, fg, _ = assigner(scores, pred, pts, strides, labels, gt, mask)
    inside = ((pts > 10) & (pts < 40)).all(1)
    assert fg.sum() == 3 and torch.all(inside[fg[0]])
    assert torch.all(t_labels[fg] == 1) and torch.allclose(t_boxes[fg], gt[0].expand(3, 4))
    # Soft targets: the best anchor gets the best IoU, the class column only.
    best_iou = bbox_iou(gt[0], pred[0][fg[0]], ciou=True).max()
    assert torch.isclose(t_scores[fg][:, 1].max(), best_iou, atol=1e-5)
    assert torch.all(t_scores[..., 0] == 0)
    # A 3x3 px target between anchor centres holds none of them: only the centre radius assigns it.
    tiny_gt = torch.tensor([[[13.0, 13.0, 16.0, 16.0]]])
    _, _, _, fg0, _ = TaskAlignedAssigner(topk=3)(scores, pred, pts, strides, labels, tiny_gt, mask)
    _, _, _, fg1, _ = TaskAlignedAssigner(topk=3, center_radius=1.0)(
        scores, pred, pts, strides, labels, tiny_gt, mask
    )
    assert fg0.sum() == 0 and fg1.sum() > 0


def test_centre_radius_in_the_finest_stride_keeps_coarse_anchors_away_from_tiny_boxes():
    """An 8 px box: in its own stride (32 px) every stride-32 anchor near it is a candidate; in 8 px none."""
    pts, strides = make_anchors([(8, 8), (2, 2)], (8, 32), torch.device("cpu"), torch.float32)
    pts = pts * strides  # pixels
    on_p3 = strides[:, 0] == 8
    gt = torch.tensor([[[30.0, 14.0, 38.0, 22.0]]])  # centre (34, 18), no anchor at a tie distance
    dist = (pts - torch.tensor([34.0, 18.0])).abs().amax(1)  # Chebyshev distance to the centre
    own_stride = TaskAlignedAssigner(center_radius=1.0, center_radius_stride="own")
    own = own_stride._candidates(pts, strides, gt)[0, 0].bool()
    fine = TaskAlignedAssigner(center_radius=1.0)._candidates(pts, strides, gt)[0, 0].bool()  # default
    assert torch.equal(own, dist < strides[:, 0]) and torch.equal(fine, dist < 8)
    assert own[~on_p3].all() and not fine[~on_p3].any()  # all four stride-32 anchors, then none
    assert torch.equal(fine[on_p3], own[on_p3]) and fine.sum() == 4  # the 2x2 stride-8 anchors around it
    with pytest.raises(ValueError, match="center_radius_stride"):
        TaskAlignedAssigner(center_radius_stride="coarsest")


def test_pad_targets_groups_boxes_by_image():
    targets = torch.tensor([[1, 0, 1, 1, 2, 2], [0, 2, 3, 3, 4, 4], [1, 1, 5, 5, 6, 6]], dtype=torch.float32)
    labels, boxes, mask = YoloLoss.pad_targets(targets, 3)
    assert labels.shape == (3, 2, 1) and mask[:, :, 0].tolist() == [
        [True, False],
        [True, True],
        [False, False],
    ]
    assert labels[1, :, 0].tolist() == [0, 1] and boxes[1, 1].tolist() == [5, 5, 6, 6]


def test_loss_is_finite_without_targets_and_the_model_overfits_one_batch():
    torch.manual_seed(0)
    net = tiny(n_classes=2, p2=True)
    loss_fn = YoloLoss(center_radius=1.0)
    images = torch.rand(2, 3, 64, 64)
    images[0, :, 20:28, 30:40] = 0.0  # dark targets on a bright-noise background
    images[1, :, 40:46, 10:14] = 1.0
    targets = torch.tensor([[0, 0, 30, 20, 40, 28], [1, 1, 10, 40, 14, 46]], dtype=torch.float32)
    empty, _ = loss_fn(net, net(images), torch.zeros(0, 6))
    assert torch.isfinite(empty) and empty > 0
    opt = torch.optim.AdamW(net.parameters(), lr=0.01)
    first = None
    # 80 steps: at 40 the lr-0.01 trajectory still swings, and whether the top anchor clears 0.3 there
    # depended on the CPU's kernels (0.22 on one thread of an AMD EPYC, 0.81 on two); at 80 seeds 0-3
    # give 0.81-0.98 with IoU 0.92-0.98 on one or two threads.
    for _ in range(80):
        loss, parts = loss_fn(net, net(images), targets)
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = first if first is not None else float(loss.detach())
        assert parts["positives"] > 0
    assert float(loss.detach()) < 0.5 * first
    with torch.no_grad():  # train-mode BN (batch statistics): running stats lag after 80 steps
        boxes, scores = net.predict(net(images))
    best = scores[0, :, 0].argmax()  # the most confident class-0 anchor sits on the target
    assert scores[0, best, 0] > 0.3 and box_iou(boxes[0, best][None], targets[:1, 2:]).item() > 0.5


def test_batchnorm_momentum_is_configurable():
    assert {m.momentum for m in tiny().modules() if isinstance(m, torch.nn.BatchNorm2d)} == {0.03}
    assert {m.momentum for m in tiny(bn_momentum=0.1).modules() if isinstance(m, torch.nn.BatchNorm2d)} == {
        0.1
    }


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="scale"):
        YoloDetector(n_classes=2, scale="x")
    with pytest.raises(ValueError, match="multiple of 32"):
        YoloDetector(n_classes=2, image_size=100)
    with pytest.raises(ValueError, match="class names"):
        YoloDetector(n_classes=2, class_names=["a"])
    assert np.isfinite(float(tiny().export_spec().atol))
