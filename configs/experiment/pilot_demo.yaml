# @package _global_
# The README's main job (`make demo`): a small synthetic world generated on first use, PiLoT trained
# for a few CPU minutes at 128x96, then exported and flown over the held-out region by the runtime
# (`uavloc evaluate`). Same model and loss as pilot_synth; only the data and schedule are smaller.
defaults:
  - override /data: geoloc_synth
  - override /model: pilot

tags: [pilot, synthetic, demo]
monitor:
  metric: val/recall_5m_5deg
  mode: max
trainer:
  max_epochs: 4
  limit_train_batches: 100
  limit_val_batches: 15
  gradient_clip_val: 1.0
model:
  optimizer:
    lr: 0.0003
  net:
    net:
      export_size: [96, 128]
data:
  root: ${paths.data_dir}/synth/world_demo_seed${data.synth.seed}
  synth:
    regions: swiss_midland,tuscany,bavaria_hills,iowa_grid
    conditions: sunny,cloudy
    altitudes_m: [200]
    frames: 60
    width: 128
    height: 96
    map_size_m: 1024
    vehicles: 4
  image_size: [128, 96]
  test_regions: [iowa_grid]
test: false
