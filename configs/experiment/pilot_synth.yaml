# @package _global_
# PiLoT on the synthetic world at 256x192 (CPU-sized): python -m train experiment=pilot_synth
defaults:
  - override /data: geoloc_synth
  - override /model: pilot

tags: [pilot, synthetic]
monitor:
  metric: val/recall_5m_5deg
  mode: max
trainer:
  max_epochs: 10
  gradient_clip_val: 1.0
model:
  optimizer:
    lr: 0.0003
# python -m train.eval experiment=pilot_synth ckpt_path=best scores these too:
task_overrides:
  baselines: [single_hypothesis, grey_lm, sift_pnp, orb_pnp]
