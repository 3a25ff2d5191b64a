# PiLoT training pairs from the synthetic world (datasets/geoloc), generated on first use with
# `python -m datasets.synth world` options; regions are split train/val/test (never frames).
_target_: datasets.geoloc.dataset.GeoLocDataModule
root: ${paths.data_dir}/synth/world_seed${data.synth.seed}
synthesize_if_missing: true
synth:
  regions: swiss_midland,bavaria_hills,iowa_grid,ohio_suburbs,tuscany
  conditions: sunny,cloudy,fog,night
  altitudes_m: [200, 400]
  flights: barrel_roll
  frames: 120
  seed: 0
  width: 256
  height: 192
  hfov_deg: 60.0
  map_size_m: 1536
  dsm_res_m: 2.0
  ortho_res_m: 0.5
  vehicles: 4
  people: 0
# (width, height) the query is resized to (null: as stored); the reference is rendered at it.
image_size: [256, 192]
# Prior error per axis, uniform in +-max (papers/000 Table 2 convergence limits).
perturbation:
  pitch_deg: 2.7
  yaw_deg: 3.5
  roll_deg: 3.2
  tx_m: 5.6
  ty_m: 8.1
  tz_m: 7.4
  scale: 1.0
test_regions: null
split_fractions: [0.6, 0.2, 0.2]
split_seed: 0
split: test
batch_size: 4
eval_batch_size: 4
num_workers: 1
pin_memory: false
persistent_workers: true
# Workers render with EGL: spawn them (a forked worker inherits the parent's GL driver threads and hangs).
multiprocessing_context: spawn
seed: ${seed}
