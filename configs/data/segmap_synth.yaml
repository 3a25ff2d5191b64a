# Synthetic segment set in the segmappy layout, generated on first use (python -m datasets.synth segments).
_target_: datasets.segmap.datamodule.SegmentDataModule
root: ${paths.data_dir}/synth/segments_seed${data.synth.seed}
synthesize_if_missing: true
# datasets.segmap.synth.SynthConfig: objects, observations per object, points per observation.
synth:
  n_objects: 400
  views: 6
  seed: 0
  points_min: 200
  points_max: 2000
  dense_samples: 24000
voxels: ${model.net.voxels}
min_extent_m: ${model.net.min_extent_m}
center: ${model.net.center}
align: ${model.net.align}
# segmappy's augmentation: rotation about z, point drop, plane cut.
augment:
  max_angle_rad: 3.141592653589793
  drop_min: 0.0
  drop_max: 0.1
  cut_min: 0.0
  cut_max: 0.5
  cut_probability: 1.0
  jitter_sigma_m: 0.0
min_observations: 2
use_matches: true
split_fractions: [0.7, 0.15, 0.15]
split_seed: 0
split: test
batch_size: 64
eval_batch_size: 256
num_workers: 2
pin_memory: false
persistent_workers: true
seed: ${seed}
