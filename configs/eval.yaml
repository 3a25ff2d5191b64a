# python -m train.eval experiment=<name> ckpt_path=<file|last|best> [data.split=test]
defaults:
  - _self_
  - data: null
  - model: null
  - callbacks: eval
  - logger: tensorboard
  - trainer: cpu
  - paths: default
  - hydra: default
  - experiment: null

task_name: eval
run_name: ${hydra:runtime.choices.experiment}
tags: []
seed: 42
ckpt_path: ???
# Where ckpt_path=last/best are looked up: the training run of the same name.
train_dir: ${paths.log_dir}/train/${run_name}
# Settings of the trained task to change for this evaluation only (e.g. baselines: [...]).
task_overrides: {}
monitor:
  metric: val/loss
  mode: min
