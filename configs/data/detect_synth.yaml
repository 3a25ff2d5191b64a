# Synthetic small aerial targets over sky/cloud/terrain (datasets/synth/aerial_targets.py), YOLO + COCO,
# generated on first use; split by sequence.
_target_: datasets.detect.datamodule.DetectDataModule
root: ${paths.data_dir}/synth/aerial_targets_seed${data.source.seed}
format: yolo
annotations: null
source:
  kind: synth
  sequences: 200
  frames_per_sequence: 5
  width: 320
  height: 256
  targets_per_frame: [1, 4]
  size_px: [3.0, 30.0]
  motion_blur_px: [0.0, 6.0]
  terrain_fraction: 0.4
  terrain_frames: 8
  terrain_world: null
  terrain_regions: [swiss_midland, tuscany]
  ir_fraction: 0.2
  split_fractions: [0.7, 0.15, 0.15]
  seed: 0
image_size: 320
max_epochs: ${trainer.max_epochs}
groups_include: null
max_images_per_split: null
augment:
  mosaic: 1.0
  close_mosaic: 3
  degrees: 0.0
  translate: 0.1
  scale: 0.5
  shear: 0.0
  hsv_h: 0.015
  hsv_s: 0.7
  hsv_v: 0.4
  fliplr: 0.5
  flipud: 0.0
  copy_paste: 0.5
  copy_paste_max: 3
  copy_paste_scale: [0.7, 1.4]
  min_box_px: 1.0
  min_area_ratio: 0.1
split_fractions: [0.7, 0.15, 0.15]
split_seed: 0
split: test
batch_size: 16
eval_batch_size: 32
num_workers: 2
pin_memory: false
persistent_workers: true
seed: ${seed}
