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
  # Test-time settings baked into the graph (Mask R-CNN-lite only; null = the checkpoint's). A
  # runtime graph for `uavloc segment`/`navigate`, which keep score >= 0.5: inference.score_thresh=0.5
  # runs the mask head only on what the runtime keeps (docs/maskrcnn_lite.md).
  inference:
    score_thresh: null
    detections_per_img: null
    rpn_post_nms_top_n: null
    # IoU of the RPN's NMS (trained: 0.7); lower keeps fewer near-duplicates among the top proposals
    rpn_nms_thresh: null
    min_size: null
    max_size: null
