# SegMap descriptor (papers/002 section 3.6, segmappy's CNN).
_target_: train.tasks.segmap.SegMapTask
net:
  _target_: models.segmap.SegMapNet
  # One class per training identity; null takes it from the data.
  n_classes: null
  voxels: [32, 32, 16]
  conv_channels: [32, 64, 64]
  dense_units: 512
  descriptor_dim: 64
  dropout: 0.5
  descriptor_dropout: 0.35
  conv_batchnorm: false
  decoder_channels: 32
  # How a segment becomes a grid (the data reads these; the export carries them to the runtime).
  align: true
  center: mean
  min_extent_m: 0.1
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  # segmappy trains with 1e-4 for 256 epochs; short CPU runs use a larger step.
  lr: 0.0001
  weight_decay: 0.0
scheduler: null
# segmappy: loss = 1 * cross-entropy + 200 * reconstruction BCE (occupied:empty = 0.9:0.1).
loss_c_weight: 1.0
loss_r_weight: 200.0
occupied_weight: 0.9
retrieval_ks: [1, 5]
max_eval_pairs: 2000000
