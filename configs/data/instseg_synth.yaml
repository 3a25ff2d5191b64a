# Synthetic RGB-D indoor rooms (the thesis's 7 classes) in COCO + RLE, generated on first use
# (python -m datasets.synth indoor); split by room flight, never by frame.
_target_: datasets.instseg.datamodule.InstanceSegDataModule
annotations: ${paths.data_dir}/synth/indoor_seed${data.synth.seed}/annotations.json
image_root: null
val_annotations: null
test_annotations: null
synthesize_if_missing: true
# datasets.synth.indoor.IndoorConfig
synth:
  rooms: 12
  seed: 0
  width: 640
  height: 480
  fx: 386.0
  fy: 386.0
  room_size_m: 10.0
  mapping_seconds: 12.0
  mapping_hz: 5.0
  testing_seconds: 0.0
  testing_hz: 30.0
  min_mask_pixels: 80
  depth_noise_per_m2: 0.002
flip_prob: 0.5
split_fractions: [0.7, 0.15, 0.15]
split_seed: 0
split: test
batch_size: 4
eval_batch_size: 4
num_workers: 2
pin_memory: false
persistent_workers: true
seed: ${seed}
