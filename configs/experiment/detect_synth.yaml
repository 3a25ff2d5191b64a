# @package _global_
# Small-target detector on synthetic aerial targets: python -m train experiment=detect_synth
# YOLOv8n width/depth with the extra stride-4 (P2) level and centre-radius candidates for tiny boxes.
defaults:
  - override /data: detect_synth
  - override /model: yolo

tags: [detect, yolo, synthetic]
monitor:
  metric: val/mAP50_95
  mode: max
trainer:
  max_epochs: 30
model:
  net:
    p2: true
    bn_momentum: 0.1
  loss:
    center_radius: 1.0
