# Every entry is a Lightning callback; disable one with callbacks.<name>=null.
model_checkpoint:
  _target_: pytorch_lightning.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best
  monitor: ${monitor.metric}
  mode: ${monitor.mode}
  save_top_k: 1
  save_last: true
  # A crash loses at most this many epochs (or set every_n_train_steps for long epochs).
  every_n_epochs: 1
  auto_insert_metric_name: false
  enable_version_counter: false
learning_rate_monitor:
  _target_: pytorch_lightning.callbacks.LearningRateMonitor
  logging_interval: epoch
progress_bar:
  _target_: pytorch_lightning.callbacks.TQDMProgressBar
  refresh_rate: 10
model_summary:
  _target_: pytorch_lightning.callbacks.ModelSummary
  max_depth: 2
epoch_seed:
  _target_: train.callbacks.EpochSeed
  seed: ${seed}
eval_plots:
  _target_: train.callbacks.EvalPlots
  output_dir: ${paths.output_dir}
  on_validation: false
rank_consistency:
  _target_: train.callbacks.RankConsistencyCheck
  output_dir: ${paths.output_dir}
