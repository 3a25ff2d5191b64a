# Every entry is a Lightning callback; disable one with callbacks.<name>=null.
# best.ckpt: the best value of ${monitor.metric} so far.
model_checkpoint:
  _target_: pytorch_lightning.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best
  monitor: ${monitor.metric}
  mode: ${monitor.mode}
  save_top_k: 1
  save_last: false
  every_n_epochs: 1
  auto_insert_metric_name: false
  enable_version_counter: false
# last.ckpt: rewritten (atomically) at every interval whatever the metric did, so a crash or Ctrl-C
# loses at most one interval and ckpt_path=last resumes. Lightning's own save_last only refreshes
# last.ckpt when a top-k checkpoint was saved too, hence a second callback.
last_checkpoint:
  _target_: pytorch_lightning.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  # Or every_n_train_steps=<n> (with every_n_epochs=null) for long epochs.
  every_n_epochs: 1
  every_n_train_steps: null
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
step_seed:
  _target_: train.callbacks.StepSeed
  seed: ${seed}
eval_plots:
  _target_: train.callbacks.EvalPlots
  output_dir: ${paths.output_dir}
  on_validation: false
rank_consistency:
  _target_: train.callbacks.RankConsistencyCheck
  output_dir: ${paths.output_dir}
