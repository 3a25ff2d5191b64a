# LandNet with Table 5's middle transformer (embedding 576, 9 heads).
defaults:
  - landnet
  - _self_

net:
  embed_dim: 576
  num_heads: 9
method_name: LandNet-576
