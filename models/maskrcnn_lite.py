"""Mask R-CNN-lite: torchvision's ``MaskRCNN`` on a light backbone + FPN (papers/002 sections 2.4, 3.4).

Backbones (``backbone=``):

- ``mobilenet_v3_large_fpn``: torchvision MobileNetV3-Large, its last two stages (strides 16/32)
  into an FPN plus a max-pool level, as torchvision's ``fasterrcnn_mobilenet_v3_large_fpn``;
- ``mobileone_s0_fpn``: the project's timm MobileOne-S0 encoder (as in ``models/mobileone_unet``),
  strides 4/8/16/32 (``fpn_min_stride=4``, the default: the P2 level small segments need; 8 drops it) into an FPN
  plus a max-pool level; reparameterised before export;
- ``mobileone_s1_fpn`` ... ``mobileone_s4_fpn``: the same FPN on timm's wider MobileOne encoders
  (in benchmarks/maskrcnn_compare.py S1 is the closest to ResNet-50; S2/S3 with a narrower FPN
  were not better at the same budget);
- ``resnet50_fpn``: torchvision's ResNet-50 FPN (the thesis's model; the benchmark's reference).

Lite settings (input size, RPN proposals, box representation size, mask head width, detections
per image) are constructor arguments, i.e. config keys. ``head_norm="batchnorm"`` puts trained
BatchNorm in the FPN, the RPN conv and the mask head convs, as torchvision's ``_v2`` Mask R-CNN
does (from-scratch detectors often train better with normalised heads; on MobileOne-S1 at
benchmarks/maskrcnn_compare.py's budget it did not gain, so it is off by default); the exported
graph folds it into the convs (no runtime cost). Nothing is downloaded: all builders get
``weights=None``; ``weights_path`` (a full state dict of this class or of a torchvision Mask
R-CNN; non-matching shapes are skipped, as the thesis loads "only the same parts") and
``backbone_weights_path`` (the backbone body) load local files.

Labels follow torchvision: 0 is background, class ``c`` of ``class_names`` is label ``c + 1``.
The exported graph (TorchScript exporter, ``dynamo=False``; batch 1, dynamic H and W) takes an RGB
image in [0, 1] and returns ``boxes [N,4]`` (x1 y1 x2 y2, pixels of the input), ``labels [N]``,
``scores [N]`` and ``roi_masks [N,1,M,M]`` (probabilities in each box, M = 2 x ``mask_roi_size``,
pasted by the runtime for the detections it keeps) or, with ``export_masks: image``, torchvision's
``masks [N,1,H,W]`` pasted inside the graph; N may be 0.
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import BackboneWithFPN, resnet_fpn_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.models.detection.transform import resize_boxes
from torchvision.ops import Conv2dNormActivation, FeaturePyramidNetwork
from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

from models.export_api import ExportSpec
from models.registry import register_model
from models.roi_pool import GatherMergeRoIAlign
from uavloc.errors import MissingFileError
from uavloc.model_metadata import TensorSpec

FAMILY = "maskrcnn"
MOBILEONE_BACKBONES = tuple(f"mobileone_s{i}_fpn" for i in range(5))
BACKBONES = ("mobilenet_v3_large_fpn", *MOBILEONE_BACKBONES, "resnet50_fpn")
# Normalisation of the FPN, RPN conv and mask head: none (torchvision's v1 heads) or trained BN.
HEAD_NORMS = {"none": None, "batchnorm": nn.BatchNorm2d}
# Exported masks: "roi" = [N,1,M,M] probabilities the runtime pastes into the boxes it keeps;
# "image" = [N,1,H,W] pasted inside the graph, as torchvision exports them.
EXPORT_MASKS = ("roi", "image")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class TimmFPNBackbone(nn.Module):
    """A timm ``features_only`` encoder + torchvision FPN with ``out_channels`` (MaskRCNN's contract)."""

    def __init__(
        self,
        name: str,
        out_indices: Sequence[int],
        fpn_channels: int,
        weights_path: str | None,
        norm_layer: type[nn.Module] | None = None,
    ):
        super().__init__()
        import timm

        kwargs = {}
        if weights_path:  # local weights only
            kwargs = dict(pretrained=True, pretrained_cfg_overlay=dict(file=str(weights_path)))
        self.body = timm.create_model(name, features_only=True, out_indices=tuple(out_indices), **kwargs)
        self.fpn = FeaturePyramidNetwork(
            self.body.feature_info.channels(),
            fpn_channels,
            extra_blocks=LastLevelMaxPool(),
            norm_layer=norm_layer,
        )
        self.out_channels = int(fpn_channels)

    def forward(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        features = self.body(x)
        return self.fpn(OrderedDict((str(i), f) for i, f in enumerate(features)))


def _mobilenet_backbone(
    fpn_channels: int,
    trainable_layers: int,
    weights_path: str | None,
    norm_layer: type[nn.Module] | None = None,
) -> nn.Module:
    """MobileNetV3-Large FPN as torchvision's ``_mobilenet_extractor`` but with a settable FPN width."""
    from torchvision.models import mobilenet_v3_large

    body = mobilenet_v3_large(weights=None).features
    if weights_path:
        _load_partial(body, weights_path, prefix_candidates=("features.", "backbone.body.", ""))
    stage_indices = [0] + [i for i, b in enumerate(body) if getattr(b, "_is_cn", False)] + [len(body) - 1]
    num_stages = len(stage_indices)
    freeze_before = len(body) if trainable_layers == 0 else stage_indices[num_stages - trainable_layers]
    for block in body[:freeze_before]:
        for p in block.parameters():
            p.requires_grad_(False)
    returned = [num_stages - 2, num_stages - 1]
    return_layers = {f"{stage_indices[k]}": str(v) for v, k in enumerate(returned)}
    in_channels = [body[stage_indices[i]].out_channels for i in returned]
    return BackboneWithFPN(
        body, return_layers, in_channels, fpn_channels, extra_blocks=LastLevelMaxPool(), norm_layer=norm_layer
    )


def _load_partial(module: nn.Module, path: str | Path, prefix_candidates: Sequence[str] = ("",)) -> int:
    """Load the tensors of a local state dict whose names and shapes match; returns how many."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{path}: weights file not found; fix: pass a local .pth state dict or null")
    state = torch.load(path, map_location="cpu", weights_only=True)
    state = state.get("state_dict", state.get("model", state)) if isinstance(state, dict) else state
    own = module.state_dict()
    taken = {}
    for key, value in state.items():
        for prefix in prefix_candidates:
            name = key[len(prefix) :] if key.startswith(prefix) else None
            if name is not None and name in own and own[name].shape == value.shape:
                taken[name] = value
                break
    if not taken:
        raise ValueError(
            f"{path}: no tensor matches this model by name and shape; fix: pass matching weights"
        )
    module.load_state_dict(taken, strict=False)
    return len(taken)


def _separable_conv(channels: int, relu: bool) -> nn.Sequential:
    """3x3 depthwise + 1x1 pointwise: ~1/8 of a dense 3x3's multiply-adds at 128 channels."""
    layers: list[nn.Module] = [
        nn.Conv2d(channels, channels, 3, padding=1, groups=channels),
        nn.Conv2d(channels, channels, 1),
    ]
    return nn.Sequential(*layers, *([nn.ReLU(inplace=True)] if relu else []))


def _make_separable(detector: MaskRCNN) -> None:
    """Depthwise-separable FPN output convs and RPN conv (SSDLite-style heads).

    At 640x480 the dense 3x3 convs on the stride-4 level (FPN output + RPN) cost about as much as
    the whole MobileOne-S1 encoder in onnxruntime; torchvision has no separable option for them.
    """
    fpn = detector.backbone.fpn
    for i, block in enumerate(fpn.layer_blocks):
        fpn.layer_blocks[i] = _separable_conv(block[0].in_channels, relu=False)
    conv = detector.rpn.head.conv
    detector.rpn.head.conv = nn.Sequential(
        *(_separable_conv(layer[0].in_channels, relu=True) for layer in conv)
    )


def _normalise_rpn_conv(detector: MaskRCNN, norm_layer: type[nn.Module]) -> None:
    """The RPN's 3x3 conv with a norm before its ReLU (torchvision's ``RPNHead`` takes no norm)."""
    head = detector.rpn.head
    convs = []
    for layer in head.conv:
        block = Conv2dNormActivation(layer[0].in_channels, layer[0].out_channels, 3, norm_layer=norm_layer)
        nn.init.normal_(block[0].weight, std=0.01)  # RPNHead's initialisation
        convs.append(block)
    head.conv = nn.Sequential(*convs)


class MaskRCNNExport(nn.Module):
    """One image [1,3,H,W] in [0,1] -> (boxes, labels, scores, masks): the exported graph.

    ``paste_masks=False`` returns the RoI-resolution mask probabilities ``[N,1,M,M]``: torchvision
    pastes every detection into a full-size image in an ONNX ``Loop`` (40% of a MobileOne model's
    CPU time at 640x480, mostly for detections the runtime then drops by score), so the runtime
    (`uavloc.instseg.paste`) pastes the kept ones into their boxes instead.
    """

    def __init__(self, detector: MaskRCNN, paste_masks: bool = False):
        super().__init__()
        self.detector = detector
        self.paste_masks = bool(paste_masks)

    def forward(self, image: torch.Tensor):
        if self.paste_masks:
            out = self.detector([image[0]])[0]
            return out["boxes"], out["labels"], out["scores"], out["masks"]
        # GeneralizedRCNN.forward in eval, less the paste of its transform's postprocess.
        d = self.detector
        original_size = (image.shape[-2], image.shape[-1])
        images, _ = d.transform([image[0]])
        features = d.backbone(images.tensors)
        proposals, _ = d.rpn(images, features)
        detections, _ = d.roi_heads(features, proposals, images.image_sizes)
        out = detections[0]
        boxes = resize_boxes(out["boxes"], images.image_sizes[0], original_size)
        return boxes, out["labels"], out["scores"], out["masks"]


@register_model("maskrcnn_lite")
class MaskRCNNLite(nn.Module):
    """torchvision Mask R-CNN with lite settings; ``forward(images, targets=None)`` as torchvision's."""

    family = FAMILY

    def __init__(
        self,
        class_names: Sequence[str],
        backbone: str = "mobileone_s0_fpn",
        fpn_channels: int = 128,
        trainable_backbone_layers: int = 6,
        min_size: int = 480,
        max_size: int = 640,
        min_size_train: Sequence[int] | None = None,
        anchor_sizes: Sequence[int] = (32, 64, 128, 256, 512),
        aspect_ratios: Sequence[float] = (0.5, 1.0, 2.0),
        rpn_pre_nms_top_n_train: int = 1000,
        rpn_post_nms_top_n_train: int = 500,
        rpn_pre_nms_top_n_test: int = 500,
        rpn_post_nms_top_n_test: int = 200,
        rpn_batch_size_per_image: int = 256,
        box_batch_size_per_image: int = 256,
        representation_size: int = 512,
        mask_head_layers: Sequence[int] = (128, 128),
        mask_roi_size: int = 14,
        box_score_thresh: float = 0.05,
        box_nms_thresh: float = 0.5,
        box_detections_per_img: int = 50,
        weights_path: str | None = None,
        backbone_weights_path: str | None = None,
        image_mean: Sequence[float] = IMAGENET_MEAN,
        image_std: Sequence[float] = IMAGENET_STD,
        export_size: Sequence[int] = (240, 320),
        fpn_min_stride: int = 4,
        export_masks: str = "roi",
        separable_convs: bool = False,
        head_norm: str = "none",
    ):
        super().__init__()
        self.class_names = [str(c) for c in class_names]
        if len(self.class_names) < 1:
            raise ValueError("class_names must list at least one class (background is added)")
        if backbone not in BACKBONES:
            raise ValueError(f"backbone {backbone!r} is not one of {BACKBONES}")
        self.backbone_name = backbone
        if export_masks not in EXPORT_MASKS:
            raise ValueError(f"export_masks {export_masks!r} is not one of {EXPORT_MASKS}")
        self.export_masks = export_masks
        if head_norm not in HEAD_NORMS:
            raise ValueError(f"head_norm {head_norm!r} is not one of {tuple(HEAD_NORMS)}")
        if separable_convs and head_norm != "none":
            raise ValueError("separable_convs and head_norm together are not supported; fix: set one")
        norm = HEAD_NORMS[head_norm]
        self.mask_size = 2 * int(mask_roi_size)  # the mask predictor's deconvolution doubles the RoI
        if backbone == "mobilenet_v3_large_fpn":
            body = _mobilenet_backbone(
                int(fpn_channels), int(trainable_backbone_layers), backbone_weights_path, norm
            )
            featmaps = ["0", "1"]
        elif backbone in MOBILEONE_BACKBONES:
            if int(fpn_min_stride) not in (4, 8):
                raise ValueError(
                    f"fpn_min_stride={fpn_min_stride}: the MobileOne FPN starts at stride 4 or 8"
                )
            indices = (1, 2, 3, 4) if int(fpn_min_stride) == 4 else (2, 3, 4)  # timm stages at strides 4..32
            body = TimmFPNBackbone(
                backbone[: -len("_fpn")], indices, int(fpn_channels), backbone_weights_path, norm
            )
            featmaps = [str(i) for i in range(len(indices))]
        else:
            # Trained BN (not torchvision's frozen BN, which assumes pretrained statistics).
            body = resnet_fpn_backbone(
                backbone_name="resnet50",
                weights=None,
                norm_layer=nn.BatchNorm2d,
                trainable_layers=min(int(trainable_backbone_layers), 5),
            )
            if norm is not None:  # the same encoder, its FPN rebuilt with the head norm
                body.fpn = FeaturePyramidNetwork(
                    [256, 512, 1024, 2048], body.out_channels, LastLevelMaxPool(), norm_layer=norm
                )
            if backbone_weights_path:
                _load_partial(body.body, backbone_weights_path, ("backbone.body.", ""))
            featmaps = ["0", "1", "2", "3"]
        levels = len(featmaps) + 1  # + the max-pool level
        anchors = AnchorGenerator(
            (tuple(int(s) for s in anchor_sizes),) * levels,
            (tuple(float(a) for a in aspect_ratios),) * levels,
        )
        c = body.out_channels
        box_pool = GatherMergeRoIAlign(featmaps, output_size=7, sampling_ratio=2)
        mask_pool = GatherMergeRoIAlign(featmaps, output_size=int(mask_roi_size), sampling_ratio=2)
        n_labels = len(self.class_names) + 1
        mask_layers = [int(w) for w in mask_head_layers]
        self.detector = MaskRCNN(
            body,
            num_classes=None,
            # torchvision picks one of these per training image and the last in eval: multi-scale
            # training (the random resize of the thesis's recipe) with ``min_size`` at test time.
            min_size=tuple(int(m) for m in (min_size_train or ())) + (int(min_size),),
            max_size=int(max_size),
            image_mean=list(image_mean),
            image_std=list(image_std),
            rpn_anchor_generator=anchors,
            rpn_pre_nms_top_n_train=int(rpn_pre_nms_top_n_train),
            rpn_post_nms_top_n_train=int(rpn_post_nms_top_n_train),
            rpn_pre_nms_top_n_test=int(rpn_pre_nms_top_n_test),
            rpn_post_nms_top_n_test=int(rpn_post_nms_top_n_test),
            rpn_batch_size_per_image=int(rpn_batch_size_per_image),
            box_roi_pool=box_pool,
            box_head=TwoMLPHead(c * 7 * 7, int(representation_size)),
            box_predictor=FastRCNNPredictor(int(representation_size), n_labels),
            box_batch_size_per_image=int(box_batch_size_per_image),
            box_score_thresh=float(box_score_thresh),
            box_nms_thresh=float(box_nms_thresh),
            box_detections_per_img=int(box_detections_per_img),
            mask_roi_pool=mask_pool,
            mask_head=MaskRCNNHeads(c, mask_layers, 1, norm_layer=norm),
            mask_predictor=MaskRCNNPredictor(mask_layers[-1], mask_layers[-1], n_labels),
        )
        if separable_convs:
            _make_separable(self.detector)
        if norm is not None:
            _normalise_rpn_conv(self.detector, norm)
        self.export_size = tuple(int(s) for s in export_size)
        self.preprocessing = {
            "min_size": int(min_size),
            "max_size": int(max_size),
            "input": "RGB float [0,1], one image, any size (resized inside the graph)",
            "label_offset": 1,
            "backbone": backbone,
            "masks": export_masks,
        }
        if weights_path:
            _load_partial(self, weights_path, ("", "detector."))

    @property
    def n_classes(self) -> int:
        return len(self.class_names)

    def set_inference(
        self,
        score_thresh: float | None = None,
        detections_per_img: int | None = None,
        rpn_post_nms_top_n: int | None = None,
        min_size: int | None = None,
        max_size: int | None = None,
        rpn_nms_thresh: float | None = None,
    ) -> None:
        """Change the test-time settings (``python -m export ... export.inference.<name>=``): they
        hold no weights, so one checkpoint serves a graph for mAP evaluation (score_thresh 0.05) and
        a runtime graph that drops what the runtime would drop before the mask head runs on it. The
        changed values are recorded in the metadata (the runtime refuses a score threshold below
        the graph's)."""
        det = self.detector
        if score_thresh is not None:
            if not 0.0 <= float(score_thresh) < 1.0:
                raise ValueError(f"score_thresh={score_thresh}: must be in [0, 1)")
            det.roi_heads.score_thresh = float(score_thresh)
            self.preprocessing["score_thresh"] = float(score_thresh)
        for name, value in (("detections_per_img", detections_per_img), ("rpn_post_nms_top_n", rpn_post_nms_top_n),
                            ("min_size", min_size), ("max_size", max_size)):  # fmt: skip
            if value is not None and int(value) < 1:
                raise ValueError(f"{name}={value}: must be >= 1")
        if detections_per_img is not None:
            det.roi_heads.detections_per_img = int(detections_per_img)
            self.preprocessing["detections_per_img"] = int(detections_per_img)
        if rpn_post_nms_top_n is not None:
            det.rpn._post_nms_top_n["testing"] = int(rpn_post_nms_top_n)
            self.preprocessing["rpn_post_nms_top_n"] = int(rpn_post_nms_top_n)
        if rpn_nms_thresh is not None:  # lower: fewer near-duplicate proposals fill the top N
            if not 0.0 < float(rpn_nms_thresh) <= 1.0:
                raise ValueError(f"rpn_nms_thresh={rpn_nms_thresh}: must be in (0, 1]")
            det.rpn.nms_thresh = float(rpn_nms_thresh)
            self.preprocessing["rpn_nms_thresh"] = float(rpn_nms_thresh)
        if min_size is not None:
            det.transform.min_size = (int(min_size),)
            self.preprocessing["min_size"] = int(min_size)
        if max_size is not None:
            det.transform.max_size = int(max_size)
            self.preprocessing["max_size"] = int(max_size)

    def forward(self, images: list[torch.Tensor], targets: list[dict[str, torch.Tensor]] | None = None):
        """Training (targets given): dict of losses. Eval: one dict (boxes, labels, scores, masks) per image."""
        return self.detector(images, targets)

    def example_inputs(self, batch_size: int = 1) -> tuple[torch.Tensor]:
        return (torch.zeros(1, 3, *self.export_size),)

    # --- export protocol (models.export_api.ExportableModel) ---
    def export_module(self) -> nn.Module:
        detector = copy.deepcopy(self.detector).eval()
        if self.backbone_name in MOBILEONE_BACKBONES:
            from timm.utils import reparameterize_model

            detector.backbone.body = reparameterize_model(detector.backbone.body)
        return MaskRCNNExport(detector, paste_masks=self.export_masks == "image").eval()

    def export_spec(self) -> ExportSpec:
        n = "detections"
        return ExportSpec(
            family=FAMILY,
            inputs=[TensorSpec("image", [1, 3, "height", "width"], "float32", (0.0, 1.0), "RGB in [0, 1]")],
            outputs=[
                TensorSpec("boxes", [n, 4], "float32", None, "x1 y1 x2 y2 in input pixels"),
                TensorSpec("labels", [n], "int64", None, "1-based class (0 = background)"),
                TensorSpec("scores", [n], "float32", (0.0, 1.0), "class score"),
                (
                    TensorSpec("masks", [n, 1, "height", "width"], "float32", (0.0, 1.0), "mask probability")
                    if self.export_masks == "image"
                    else TensorSpec(
                        "roi_masks",
                        [n, 1, self.mask_size, self.mask_size],
                        "float32",
                        (0.0, 1.0),
                        "mask probability in the box, torchvision's RoI layout (uavloc.instseg.paste)",
                    )
                ),
            ],
            dynamic_batch=False,
            dynamic_axes={"image": {2: "height", 3: "width"}},
            class_names=list(self.class_names),
            normalization={
                "mean": list(self.detector.transform.image_mean),
                "std": list(self.detector.transform.image_std),
                "inside_graph": True,
            },
            preprocessing=dict(self.preprocessing),
            dynamo=False,
        )

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[torch.Tensor]:
        """Batch is fixed at 1 for this family (``batch_size`` is ignored)."""
        return (torch.rand(1, 3, *self.export_size, generator=generator),)

    def parity_inputs(self, generator: torch.Generator) -> tuple[torch.Tensor]:
        """Another image size than at trace time: proves H and W are dynamic."""
        h, w = self.export_size
        return (torch.rand(1, 3, h + 40, w - 24, generator=generator),)

    def check_export_parity(
        self, module: nn.Module, proto, spec: ExportSpec, inputs: tuple[torch.Tensor, ...]
    ):
        """Detection-level parity (not bit-for-bit: the in-graph resize shifts boxes slightly).

        Every PyTorch detection with score >= 0.3 (or in the upper half), whose score ties with no
        other (tied ones have no defined order), must have an onnxruntime detection of the same
        label with box IoU >= 0.9 and soft mask IoU >= 0.8 -- at least 95% of them (near-ties may swap
        across the NMS / top-k cut); reported in the ParityReport's fields.
        """
        import onnxruntime as ort

        from export.onnx_export import ParityReport  # the exporter imports models, not vice versa

        session = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"])
        got = session.run(None, {"image": inputs[0].numpy()})
        with torch.no_grad():
            want = [t.numpy() for t in module(*inputs)]
        stats = detection_parity(want, got)
        return ParityReport(
            batch_size=1,
            max_abs={"box_iou_min": stats["box_iou_min"], "mask_iou_min": stats["mask_iou_min"]},
            max_rel={"matched_fraction": stats["matched_fraction"], "n_torch": stats["n_torch"]},
            passed=bool(stats["passed"]),
        )


def detection_parity(
    want, got, score_min: float = 0.3, box_iou: float = 0.9, mask_iou: float = 0.8, min_matched: float = 0.95
) -> dict:
    """Match (boxes, labels, scores, masks) of two runs; numpy, used by the export parity check."""
    import numpy as np

    wb, wl, ws, wm = want
    gb, gl, gs, gm = got
    # An untrained net scores everything near 1/classes: then the upper half of its detections.
    keep = ws >= min(score_min, float(np.median(ws))) if len(ws) else ws > 0
    # Detections whose score ties with another's have no defined order: which of them survive NMS
    # and the top-k cut is arbitrary in either runtime, so they are not compared.
    if len(ws) > 1:
        order = np.sort(ws)
        gaps = np.diff(order)
        tied_values = order[1:][gaps <= 1e-6]
        keep &= ~np.isin(ws, np.concatenate([tied_values, order[:-1][gaps <= 1e-6]]))
    wb, wl, wm = wb[keep], wl[keep], wm[keep]
    if len(wb) == 0:
        return {
            "passed": True,
            "box_iou_min": 1.0,
            "mask_iou_min": 1.0,
            "matched_fraction": 1.0,
            "n_torch": 0,
        }
    if len(gb) == 0:
        return {
            "passed": False,
            "box_iou_min": 0.0,
            "mask_iou_min": 0.0,
            "matched_fraction": 0.0,
            "n_torch": len(wb),
        }
    lt = np.maximum(wb[:, None, :2], gb[None, :, :2])
    rb = np.minimum(wb[:, None, 2:], gb[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area = lambda b: np.prod(np.clip(b[:, 2:] - b[:, :2], 0, None), axis=1)  # noqa: E731
    iou = inter / np.maximum(area(wb)[:, None] + area(gb)[None] - inter, 1e-9)
    iou = np.where(wl[:, None] == gl[None], iou, 0.0)
    best = iou.argmax(axis=1)
    best_iou = iou[np.arange(len(wb)), best]
    # Soft IoU of the probabilities (equal to the binary IoU for 0/1 masks): a weak model's masks
    # hover near 0.5, where thresholding turns a 1e-3 difference into a flipped pixel.
    a = np.clip(wm[:, 0].astype(np.float64), 0, 1)
    b = np.clip(gm[best, 0].astype(np.float64), 0, 1)
    inter_m = np.minimum(a, b).sum(axis=(1, 2))
    union_m = np.maximum(a, b).sum(axis=(1, 2))
    m_iou = np.where(union_m > 0, inter_m / np.maximum(union_m, 1e-12), 1.0)  # both empty: they agree
    ok = (best_iou >= box_iou) & (m_iou >= mask_iou)
    return {
        # near-equal scores may still swap across the NMS / top-k cut: a small unmatched share is allowed
        "passed": bool(ok.mean() >= min_matched),
        "box_iou_min": float(best_iou.min()),
        "mask_iou_min": float(m_iou.min()),
        "matched_fraction": float(ok.mean()),
        "n_torch": int(len(wb)),
    }
