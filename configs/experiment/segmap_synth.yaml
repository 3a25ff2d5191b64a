# @package _global_
# SegMap descriptor on the synthetic segment set: python -m train experiment=segmap_synth
defaults:
  - override /data: segmap_synth
  - override /model: segmap

tags: [segmap, synthetic]
monitor:
  metric: val/roc_auc
  mode: max
trainer:
  max_epochs: 30
model:
  optimizer:
    lr: 0.0005
