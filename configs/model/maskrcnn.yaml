# Mask R-CNN-lite (papers/002 sections 2.4, 3.4): torchvision MaskRCNN on a light backbone + FPN.
_target_: train.tasks.instseg.InstanceSegTask
net:
  _target_: models.maskrcnn_lite.MaskRCNNLite
  # null takes the class names from the COCO file of the data.
  class_names: null
  # mobileone_s0_fpn (chosen by benchmarks/maskrcnn_compare.py) | mobileone_s1_fpn..mobileone_s4_fpn (wider) | mobilenet_v3_large_fpn |
  # resnet50_fpn (the thesis's, the benchmark reference)
  backbone: mobileone_s0_fpn
  fpn_channels: 128
  # First FPN level of mobileone_s0_fpn: 4 (strides 4/8/16/32; 3.7x the segm mAP of 8 in
  # benchmarks/maskrcnn_compare.py at 2x its latency) or 8 (strides 8/16/32).
  fpn_min_stride: 4
  # Depthwise-separable 3x3 convs in the FPN outputs and the RPN head (SSDLite-style): at 640x480 the
  # dense ones on the stride-4 level cost about as much as a MobileOne-S1 encoder.
  separable_convs: false
  # none | batchnorm: trained BN in the FPN, RPN conv and mask head convs (torchvision's v2 heads); the
  # exported graph folds it into the convs, so it costs nothing at run time. No gain on S1 at the
  # benchmark's budget (docs/maskrcnn_lite.md).
  head_norm: none
  trainable_backbone_layers: 6
  # Test-time short side / long-side cap; training picks one of min_size_train per image (random resize).
  min_size: 480
  max_size: 640
  min_size_train: [384, 416, 448, 480, 512]
  anchor_sizes: [32, 64, 128, 256, 512]
  aspect_ratios: [0.5, 1.0, 2.0]
  rpn_pre_nms_top_n_train: 1000
  rpn_post_nms_top_n_train: 500
  rpn_pre_nms_top_n_test: 500
  rpn_post_nms_top_n_test: 200
  rpn_batch_size_per_image: 256
  box_batch_size_per_image: 256
  representation_size: 512
  mask_head_layers: [128, 128]
  mask_roi_size: 14
  box_score_thresh: 0.05
  box_nms_thresh: 0.5
  box_detections_per_img: 50
  # Local files only (nothing is downloaded): a Mask R-CNN state dict (matching tensors are loaded)
  # and/or backbone-body weights.
  weights_path: null
  backbone_weights_path: null
  export_size: [240, 320]
  # Exported masks: roi = [N,1,28,28] probabilities the runtime pastes into the boxes it keeps
  # (benchmarks/maskrcnn_profile.py: the in-graph paste of every detection was 40% of the CPU time);
  # image = [N,1,H,W] pasted inside the graph, as torchvision exports them.
  export_masks: roi
# The thesis's 1x schedule: SGD lr 0.02, momentum 0.9, weight decay 5e-4, warm-up, x0.1 at 8 and 11 of 12.
optimizer:
  _target_: torch.optim.SGD
  _partial_: true
  lr: 0.02
  momentum: 0.9
  weight_decay: 0.0005
scheduler:
  _target_: train.tasks.instseg.warmup_multistep
  _partial_: true
  warmup_iters: 500
  warmup_factor: 0.001
  milestones: [8, 11]
  gamma: 0.1
scheduler_interval: step
mask_threshold: 0.5
n_figures: 4
figure_score_threshold: 0.5
