# @package _global_
# Small-target detector on the real Halmstad clips, held-out clips as val/test:
#   python -m train experiment=detect_halmstad                       (IR, thermal)
#   python -m train experiment=detect_halmstad data.source.modality=V run_name=detect_halmstad_V
defaults:
  - override /data: detect_halmstad
  - override /model: yolo

tags: [detect, yolo, halmstad]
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
