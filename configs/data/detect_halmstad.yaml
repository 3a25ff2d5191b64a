# Real Halmstad drone-detection clips (../shared/data/halmstad), converted on first use to YOLO + COCO
# (datasets/detect/halmstad.py): every frame_step-th frame, clips split train/val/test stratified by
# class, one folder per modality (IR thermal 320x256 or V visible 640x512; report them separately).
_target_: datasets.detect.datamodule.DetectDataModule
root: ${paths.data_dir}/halmstad/${data.source.modality}_step${data.source.frame_step}
format: yolo
annotations: null
source:
  kind: halmstad
  source: ${paths.shared_data_dir}/halmstad
  modality: IR
  frame_step: 5
  max_frames_per_clip: null
  max_clips_per_class: null
  split_fractions: [0.6, 0.2, 0.2]
  split_seed: 0
image_size: 320
max_epochs: ${trainer.max_epochs}
groups_include: null
# Evenly spaced subset of each split (quick runs); null = all frames.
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
  copy_paste: 0.3
  copy_paste_max: 2
  copy_paste_scale: [0.7, 1.4]
  min_box_px: 1.0
  min_area_ratio: 0.1
split_fractions: [0.6, 0.2, 0.2]
split_seed: 0
split: test
batch_size: 16
eval_batch_size: 32
num_workers: 2
pin_memory: false
persistent_workers: true
seed: ${seed}
