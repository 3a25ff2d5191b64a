# The default callbacks plus an exponential moving average of the weights (any family but yolo,
# whose model.ema already does this): python -m train experiment=... callbacks=ema callbacks.ema.decay=0.998
# Validation, best.ckpt, train.eval and export use the averaged weights; last.ckpt also keeps the raw
# ones, so ckpt_path=last resumes both.
defaults:
  - default
  - _self_

ema:
  _target_: train.callbacks.EMAWeights
  # Averaging horizon ~ 1 / (1 - decay) optimizer steps (0.999: ~1000 steps).
  decay: 0.999
  update_every_n_steps: 1
  # null: from the first step. BatchNorm running statistics are averaged too.
  update_starting_at_step: null
