_target_: pytorch_lightning.Trainer
default_root_dir: ${paths.output_dir}
min_epochs: 1
max_epochs: 10
# -1: no step limit (max_epochs decides).
max_steps: -1
# Fractions (float) or batch counts (int) per epoch; null = all.
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
accumulate_grad_batches: 1
fast_dev_run: false
accelerator: cpu
devices: 1
num_nodes: 1
precision: 32-true
check_val_every_n_epoch: 1
log_every_n_steps: 10
num_sanity_val_steps: 2
gradient_clip_val: null
deterministic: false
# Our samplers (datasets/samplers.py) shard across ranks themselves and are seeded by epoch, which
# keeps resume exact; Lightning must not replace them with its own DistributedSampler.
use_distributed_sampler: false
# Checkpoints are written to a temporary file beside the target and renamed (train/checkpoint_io.py).
plugins:
  - _target_: train.checkpoint_io.AtomicCheckpointIO
