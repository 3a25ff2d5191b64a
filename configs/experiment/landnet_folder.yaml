# @package _global_
# LandNet on landing sequences you bring: python -m train experiment=landnet_folder data.root=<dir>
defaults:
  - override /data: landing_folder
  - override /model: landnet

tags: [landnet]
monitor:
  metric: val/rmse_position_m
  mode: min
trainer:
  max_epochs: 300
  gradient_clip_val: 5.0
