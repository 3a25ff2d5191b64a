# YOLO-style small-target detector (papers/001; YOLOv8 family): models/yolo.py + train/tasks/detect.py.
_target_: train.tasks.detect.DetectTask
net:
  _target_: models.yolo.YoloDetector
  # Class count and names come from the data (null = take them from it).
  n_classes: null
  class_names: null
  # YOLOv8 multipliers: n (0.33, 0.25), s (0.33, 0.50), m (0.67, 0.75), l; override one with *_multiple.
  scale: n
  depth_multiple: null
  width_multiple: null
  max_channels: null
  # Extra stride-4 (P2) head level for targets of a few pixels.
  p2: false
  reg_max: 16
  image_size: ${data.image_size}
  # BatchNorm running-statistics momentum: YOLOv8's 0.03 suits long runs; short runs (CPU) want ~0.1,
  # otherwise eval-mode (running stats) outputs lag the weights and mAP stays near zero for long.
  bn_momentum: 0.03
# AdamW or SGD (torch.optim.SGD with momentum: 0.937, nesterov: true); weight decay is set per group below.
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 0.002
  betas: [0.9, 0.999]
# null: warm-up + lr_schedule below; or any torch scheduler partial (stepped per optimizer step).
scheduler: null
scheduler_interval: step
compile: false
# YOLOv8 loss gains and task-aligned assigner; center_radius > 0 also lets anchors within that many
# strides of a tiny box's centre be candidates (0 = Ultralytics' centre-inside-box rule), in units of
# the finest level's stride at every level (center_radius_stride: finest) or of each anchor's own
# level's (own: coarse levels then claim tiny boxes they localise poorly; docs/detector.md).
loss:
  box_gain: 7.5
  cls_gain: 0.5
  dfl_gain: 1.5
  topk: 10
  alpha: 0.5
  beta: 6.0
  center_radius: 0.0
  center_radius_stride: finest
  # Box term (1 - r) (1 - CIoU) + r (1 - NWD): the normalised Wasserstein distance of the boxes as
  # Gaussians, exp(-W2 / nwd_constant px), does not vanish at zero overlap (targets of a few pixels).
  nwd_ratio: 0.0
  nwd_constant: 12.8
# Applied to conv/linear weights only (not norms, not biases), scaled by batch / nominal_batch_size.
weight_decay: 0.0005
nominal_batch_size: 64
# Linear warm-up (epochs, at least warmup_min_steps steps; biases start at warmup_bias_lr_ratio x lr),
# then cosine or linear decay to final_lr_ratio x lr. Ultralytics' warmup_bias_lr (0.1) is absolute:
# its recipe at AdamW lr 0.00125 is ratio 80 here (docs/detector.md, "The biases' warm-up").
lr_schedule: cosine
final_lr_ratio: 0.01
warmup_epochs: 3.0
warmup_min_steps: 100
warmup_bias_lr_ratio: 10.0
ema: true
ema_decay: 0.9999
ema_tau: 2000.0
# COCO protocol: keep low-confidence boxes for mAP; plots/confusion matrix at plot_conf_threshold.
eval_conf_threshold: 0.001
eval_iou_threshold: 0.7
eval_max_detections: 300
# true: every (anchor, class) pair over the threshold is a candidate, as YOLO validators score mAP
# (Ultralytics' val does); false: each anchor's best class only, as the runtime Detector by default.
eval_multi_label: false
plot_conf_threshold: 0.25
# sqrt(box area) ranges in original pixels for per-size mAP (COCO small = coco_small).
size_buckets:
  tiny: [0.0, 8.0]
  small: [8.0, 16.0]
  medium: [16.0, 32.0]
  large: [32.0, 100000.0]
  coco_small: [0.0, 32.0]
