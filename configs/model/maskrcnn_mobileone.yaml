# Mask R-CNN-lite on the project's MobileOne-S0 encoder (timm; reparameterised before export).
defaults:
  - maskrcnn

net:
  backbone: mobileone_s0_fpn
