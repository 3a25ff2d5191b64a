# @package _global_
# LandNet on synthetic runway approaches: python -m train experiment=landnet_synth
# Baselines on the same held-out approaches: posenet_synth, landnet_synth_no_fib, landnet_synth_no_acfb;
# Table 5 sizes: model=landnet_384 / landnet_576 (e.g. python -m train experiment=landnet_synth model=landnet_384).
defaults:
  - override /data: landing_synth
  - override /model: landnet

tags: [landnet, synthetic]
monitor:
  metric: val/rmse_position_m
  mode: min
trainer:
  max_epochs: 300
  gradient_clip_val: 5.0
