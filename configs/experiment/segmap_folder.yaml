# @package _global_
# SegMap descriptor on a segment database you bring: python -m train experiment=segmap_folder data.root=<dir>
defaults:
  - override /data: segmap_folder
  - override /model: segmap

tags: [segmap]
monitor:
  metric: val/roc_auc
  mode: max
trainer:
  max_epochs: 256
