# @package _global_
# Mask R-CNN-lite on a COCO file: python -m train experiment=maskrcnn_coco data.annotations=<file.json>
# (default: the 3-image labelme sample, enough to check the pipeline, not to learn).
defaults:
  - override /data: instseg_coco
  - override /model: maskrcnn

tags: [maskrcnn, coco]
monitor:
  metric: val/segm_mAP
  mode: max
trainer:
  max_epochs: 12
  gradient_clip_val: 10.0
