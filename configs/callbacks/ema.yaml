# The default callbacks plus an exponential moving average of the weights (any family but yolo,
# whose model.ema already does this): python -m train experiment=... callbacks=ema callbacks.ema.decay=0.9995
# Validation, the test after training, best.ckpt, train.eval and export use the averaged weights;
# last.ckpt also keeps the raw ones, so ckpt_path=last resumes both.
defaults:
  - default
  - _self_

ema:
  _target_: train.callbacks.EMAWeights
  # Longest memory ~ 1 / (1 - decay) optimizer steps (0.999: ~1000 steps).
  decay: 0.999
  # Decay warm-up (timm ModelEmaV3): min(decay, 1 - (1 + n) ** -warmup_power) at update n, so the
  # random initial weights fade out; null: constant decay (Lightning's EMAWeightAveraging).
  warmup_power: 0.75
  update_every_n_steps: 1
  update_starting_at_step: 0
