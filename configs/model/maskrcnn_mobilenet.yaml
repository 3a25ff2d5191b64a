# Mask R-CNN-lite on torchvision's MobileNetV3-Large FPN (strides 16/32), the other lite candidate.
# benchmarks/maskrcnn_compare.py chose MobileOne-S0 (with its stride-4 level) as the default; at stride 8
# it already ties this one on segm mAP, is ahead on bbox mAP and 2.4x faster (docs/maskrcnn_lite.md).
defaults:
  - maskrcnn

net:
  backbone: mobilenet_v3_large_fpn
