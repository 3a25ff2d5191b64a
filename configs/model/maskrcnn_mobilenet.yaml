# Mask R-CNN-lite on torchvision's MobileNetV3-Large FPN (strides 16/32), the other lite candidate.
# benchmarks/maskrcnn_compare.py chose MobileOne-S0 as the default: same segm mAP, higher bbox mAP,
# 2.4x faster at 640x480 (docs/maskrcnn_lite.md).
defaults:
  - maskrcnn

net:
  backbone: mobilenet_v3_large_fpn
