# @package _global_
# Table 6 ablation: LandNet without the Feature Interactive Block (branches meet only in the fusion).
defaults:
  - landnet_synth
  - _self_

tags: [landnet, synthetic, ablation]
model:
  net:
    fib: false
  method_name: LandNet w/o FIB
