# @package _global_
# SegMap descriptor on the synthetic segment set: python -m train experiment=segmap_synth
# configs/model/segmap.yaml is segmappy's recipe (256 epochs at lr 1e-4). This experiment is the
# short-schedule variant that learns in minutes on a CPU: batch-norm after each Conv3D, lighter
# dropout, a 10x larger step with cosine decay, and reconstruction weighted 20 instead of 200
# (measured in the issue notes: higher val ROC AUC at equal wall time).
defaults:
  - override /data: segmap_synth
  - override /model: segmap

tags: [segmap, synthetic]
monitor:
  metric: val/roc_auc
  mode: max
trainer:
  max_epochs: 12
model:
  net:
    conv_batchnorm: true
    dropout: 0.2
    descriptor_dropout: 0.1
  optimizer:
    lr: 0.002
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${trainer.max_epochs}
    eta_min: 0.00001
  loss_r_weight: 20.0
data:
  num_workers: 1
