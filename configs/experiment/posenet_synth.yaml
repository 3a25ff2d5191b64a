# @package _global_
# PoseNet baseline (ResNet-34 + MLP) on the synthetic approaches, same split, loss and evaluation as landnet_synth.
defaults:
  - override /data: landing_synth
  - override /model: posenet

tags: [posenet, landnet, synthetic, baseline]
monitor:
  metric: val/rmse_position_m
  mode: min
trainer:
  max_epochs: 300
  gradient_clip_val: 5.0
