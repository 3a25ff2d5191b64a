# Synthetic runway approaches in the landing layout (datasets/synth/approach.py), generated on first
# use into root; split by approach (never by frame), so every model sees the same held-out approaches.
_target_: datasets.landing.dataset.LandingDataModule
root: ${paths.data_dir}/synth/landing_seed${data.synth.seed}
synthesize_if_missing: true
synth:
  approaches: 12
  frames: 100
  region: airfield_temperate
  seed: 0
  # The Table 2 FLIR camera scaled to this width (same field of view; 640x512 is the real one).
  width: 160
  height: 128
  # Every n-th approach IR-like / foggy (0 = none).
  ir_every: 0
  fog_every: 0
  start_ft: 515.0
  align_ft: 300.0
  # WorldConfig overrides of the airfield map (size_m, dsm_res_m, ortho_res_m); null = the region's.
  world: null
# (height, width) the network sees.
image_size: [128, 160]
# Training augmentation (datasets/landing/augment.py); enabled=false turns it all off.
augment:
  enabled: true
  # Label-exact geometric jitter (geometry=camera): the camera turned by a random roll and pan/tilt,
  # the image warped through the lens model and the label turned with it. On 12 held-out synthetic
  # approaches at 40 epochs it cut LandNet's ΔX from 38.6 to 20.4 / 27.8 m (two seeds) and
  # PoseNet's from 25.5 to 19.3 m against no jitter, and every other axis too (docs/landnet.md,
  # "Label-exact jitter at 40 epochs").
  # The paper's (geometry=image rotation_deg=3.0 crop_scale=[0.85,1.0]) leaves the label unchanged,
  # so every augmented label is wrong; rotation_deg=0.0 pan_tilt_deg=0.0 turns the jitter off.
  geometry: camera  # image: affine, label unchanged (paper); camera: turned camera, label turned too
  rotation_deg: 3.0 # roll, uniform in [-r, r] (image: about the image centre; camera: the optical axis)
  pan_tilt_deg: 2.0 # geometry=camera only: pan and tilt, each uniform in [-p, p]
  crop_scale: [1.0, 1.0] # geometry=image only: side of the crop as a fraction of the image
  brightness: 0.3
  contrast: 0.3
  saturation: 0.3
  grey_p: 0.2
  fog_p: 0.2
  fog_density: [0.2, 0.6]
# A runway dict (threshold_lat_deg, threshold_lon_deg, threshold_alt_m, heading_compass_deg, width_m)
# instead of the one in the sequences' manifests.
runway: null
# Approach folder names for the test split (the others split train/val); null = seeded split.
test_approaches: null
# With test_approaches: the share of the other approaches held for validation (seeded by split_seed).
val_fraction: 0.15
# Without test_approaches: train/val/test shares of all approaches.
split_fractions: [0.6667, 0.0833, 0.25]
split_seed: 0
split: test
batch_size: 16
eval_batch_size: 32
num_workers: 1
pin_memory: false
persistent_workers: true
seed: ${seed}
