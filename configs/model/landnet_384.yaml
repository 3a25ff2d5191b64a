# LandNet with the lightest Table 5 transformer (embedding 384, 6 heads).
defaults:
  - landnet
  - _self_

net:
  embed_dim: 384
  num_heads: 6
method_name: LandNet-384
