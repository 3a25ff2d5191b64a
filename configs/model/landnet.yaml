# LandNet (papers/004): CNN (Table 1) + ViT branches joined by FIB, fused by ACFB, two MLP heads.
# Embedding 768 / 12 heads is the paper's final model (Table 5 last row = Table 6 first row);
# model=landnet_384 / landnet_576 are the lighter Table 5 rows.
_target_: train.tasks.landnet.LandNetTask
net:
  _target_: models.landnet.LandNet
  # (height, width); null takes data.image_size.
  image_size: null
  stem_channels: 64
  # Width of the first CNN stage's bottlenecks (Table 1: 64 -> 256 out); later stages 2x, 4x, 4x.
  cnn_width: 64
  stage_blocks: [3, 4, 3, 1]
  expansion: 4
  embed_dim: 768
  num_heads: 12
  # Transformer blocks beside each CNN stage (an FIB follows each stage).
  vit_depths: [1, 1, 1, 1]
  mlp_ratio: 4.0
  patch_size: 4
  # Table 6 ablations: fib=false runs the branches apart, acfb=false fuses without attention.
  fib: true
  acfb: true
  # Not in the paper: a learned per-channel gate on the FIB's tokens -> CNN addition, started at this
  # value (0: the branches start apart and learn to mix; null: no gate, the paper's FIB). Measured at
  # 0 in docs/landnet.md "A gated FIB": a little better position, worse angles; PoseNet still ahead.
  fib_gate_init: null
  head_hidden: 1024
  # relu (the paper's), gelu or leaky_relu: the heads' hidden activation (models/landnet.py HEAD_ACTIVATIONS).
  head_activation: relu
  dropout: 0.1
  attn_dropout: 0.0
  # Filled from the training split (runway-frame mean/std of the camera centre) and the data's runway.
  position_mean: null
  position_std: null
  runway: null
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  # Paper Sec. 4.3: lr 1e-3, weight decay 5e-4, batch 16, 300 epochs (Adam).
  lr: 0.001
  weight_decay: 0.0005
scheduler: null
# Initial learned loss balance (Table 7: sx=3, sq=0 is best).
sx: 3.0
sq: 0.0
learn_balance: true
method_name: LandNet
trajectory_plots: true
