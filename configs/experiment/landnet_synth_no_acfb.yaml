# @package _global_
# Table 6 ablation: LandNet without the ACFB attention (pooled CNN and token maps concatenated as they are).
defaults:
  - landnet_synth
  - _self_

tags: [landnet, synthetic, ablation]
model:
  net:
    acfb: false
  method_name: LandNet w/o ACFB
