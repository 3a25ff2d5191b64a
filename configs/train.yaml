# python -m train experiment=<name> [key=value ...]
# Composition order: the groups below, then the experiment (which overrides any of them).
defaults:
  - _self_
  - data: null
  - model: null
  - callbacks: default
  - logger: tensorboard
  - trainer: cpu
  - paths: default
  - hydra: default
  - experiment: null

task_name: train
# Run folder name: logs/<task_name>/<run_name>; defaults to the experiment's name.
run_name: ${hydra:runtime.choices.experiment}
tags: []
seed: 42
# Fit, then test the best checkpoint on data.split.
train: true
test: true
# null: fresh run; last: resume logs/train/<run_name>/checkpoints/last.ckpt; or a .ckpt path.
ckpt_path: null
# Fine-tune: start from the weights of a .ckpt of the same family (tensors matched by name and shape),
# with a fresh optimizer, schedule and step count. Not with ckpt_path.
init_from: null
# A fresh run into a folder that already holds checkpoints is refused unless this is true; then the
# earlier run's checkpoints/, tensorboard/, plots/ and metrics are removed before fitting.
overwrite: false
# The metric ModelCheckpoint keeps the best of (experiments set their own).
monitor:
  metric: val/loss
  mode: min
