# @package _global_
# Mask R-CNN-lite on the synthetic indoor rooms: python -m train experiment=maskrcnn_synth
# The thesis's 1x recipe (12 epochs, SGD 0.02, warm-up, steps at 8 and 11) on MobileOne-S0 FPN.
defaults:
  - override /data: instseg_synth
  - override /model: maskrcnn

tags: [maskrcnn, synthetic]
monitor:
  metric: val/segm_mAP
  mode: max
trainer:
  max_epochs: 12
  # torchvision's detection losses spike in the first steps from scratch
  gradient_clip_val: 10.0
