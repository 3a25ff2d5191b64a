progress_bar:
  _target_: pytorch_lightning.callbacks.TQDMProgressBar
  refresh_rate: 10
eval_plots:
  _target_: train.callbacks.EvalPlots
  output_dir: ${paths.output_dir}
