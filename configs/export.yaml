# python -m export experiment=<name> ckpt_path=<file|last|best>  ->  logs/export/<run_name>/<run_name>.onnx
defaults:
  - _self_
  - data: null
  - model: null
  - paths: default
  - hydra: default
  - experiment: null

task_name: export
run_name: ${hydra:runtime.choices.experiment}
seed: 0
ckpt_path: ???
train_dir: ${paths.log_dir}/train/${run_name}
monitor:
  metric: val/loss
  mode: min
export:
  # Output file; default ${paths.output_dir}/${run_name}.onnx
  path: null
  opset: 18
  # torch.export-based exporter (true) or the TorchScript-based one (false); families override.
  dynamo: true
  trace_batch_size: 2
  # The parity check runs a different batch size to prove the batch axis is dynamic.
  parity_batch_size: 3
