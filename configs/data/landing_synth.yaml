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
  # Geometric jitter is off: on the synthetic approaches the paper's (geometry=image rotation_deg=3.0
  # crop_scale=[0.85,1.0], which leaves the label unchanged) made both models' pitch error 2.7-3.9x
  # and their ΔX up to 1.5x larger, and the label-exact one (geometry=camera rotation_deg=3.0
  # pan_tilt_deg=2.0) did not beat none (docs/landnet.md, 2026-12-17).
  geometry: camera  # image: affine, label unchanged (paper); camera: turned camera, label turned too
  rotation_deg: 0.0 # roll, uniform in [-r, r] (image: about the image centre; camera: the optical axis)
  pan_tilt_deg: 0.0 # geometry=camera only: pan and tilt, each uniform in [-p, p]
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
split_fractions: [0.6667, 0.0833, 0.25]
split_seed: 0
split: test
batch_size: 16
eval_batch_size: 32
num_workers: 1
pin_memory: false
persistent_workers: true
seed: ${seed}
