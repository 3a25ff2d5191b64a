# PiLoT (papers/000): MobileOne-UNet features trained end to end through the unrolled JNGO.
_target_: train.tasks.pilot.PiLoTTask
net:
  _target_: models.pilot.PiLoT
  net:
    _target_: models.mobileone_unet.MobileOneUNet
    encoder: mobileone_s0
    # Local ImageNet weights for the encoder (nothing is downloaded): pretrained_path=/path/to/file
    pretrained_path: null
    decoder_channels: [128, 64, 32]
    feature_dim: 32
    # (height, width) of the traced export; the ONNX graph is dynamic in both.
    export_size: [192, 256]
    # Encoder input: dataset (fixed ImageNet mean/std) or per_image (each image's channel means and
    # contrast, clipped at +-input_clip): per_image gives fog and night frames a clear day's contrast
    # (SynthCity-6-like R@5m5deg 0.776 -> 0.827 at the same budget, docs/localization.md).
    input_norm: per_image
    input_clip: 5.0
  lm:
    _target_: models.lm.JNGO
    # LM iterations at the coarse / mid / fine level (the paper's 2/3/4).
    iterations: [2, 3, 4]
    # huber (the paper), cauchy or barron (the public code); on unit-norm feature residuals.
    robust: huber
    robust_scale: 0.2
    robust_alpha: 0.0
    # Per-DoF damping (rotation x3, translation x3), learned unless learn_damping=false.
    damping_init: 0.001
    learn_damping: true
    # Hypotheses kept after the coarse level.
    keep_top_k: 4
    min_valid_fraction: 0.1
    use_confidence: true
  n_anchors: 500
  # Rotation-aware sampling: yaw (about the world vertical) x pitch (about the camera x) offsets.
  yaw_offsets_deg: [0, -3, 3, -6, 6, -9, 9]
  pitch_offsets_deg: [0, -3, 3]
  translation_offsets_m: [[0, 0, 0]]
  texture_weighted_anchors: true
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 0.0001
scheduler: null
# Reprojection loss: Cauchy scale and clamp in full-resolution pixels; per-level gates on the
# error of the pose entering the level (no gradient from hopeless samples).
loss_scale_px: 2.0
loss_clamp_px: 50.0
level_gates_px: [1.0e9, 40.0, 20.0]
# Training from the prior alone (M=1) is PixLoc's recipe; evaluation always uses the hypotheses.
train_with_hypotheses: false
log_images_every_n_steps: 100
# Baselines the test pass also runs on the same pairs: single_hypothesis, grey_lm, sift_pnp, orb_pnp.
baselines: []
