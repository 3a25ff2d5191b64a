# @package _global_
# LandNet with a learned gate on the FIB's tokens -> CNN addition, started closed (not in the paper):
# the network starts as the two branches apart (as landnet_synth_no_fib) and learns how much to mix.
defaults:
  - landnet_synth
  - _self_

tags: [landnet, synthetic, variant]
model:
  net:
    fib_gate_init: 0.0
  method_name: LandNet, gated FIB
