# PoseNet baseline (ResNet + MLP heads), trained and evaluated exactly as LandNet (same task and loss).
_target_: train.tasks.landnet.LandNetTask
net:
  _target_: models.posenet.PoseNet
  image_size: null
  # torchvision resnet18 / resnet34 / resnet50, random init (weights=None: nothing downloaded).
  backbone: resnet34
  head_hidden: 1024
  # relu (the paper's), gelu or leaky_relu: the heads' hidden activation (models/landnet.py HEAD_ACTIVATIONS).
  head_activation: relu
  dropout: 0.1
  position_mean: null
  position_std: null
  runway: null
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 0.001
  weight_decay: 0.0005
scheduler: null
sx: 3.0
sq: 0.0
learn_balance: true
method_name: PoseNet
trajectory_plots: true
