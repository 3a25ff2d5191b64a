defaults:
  - default

accelerator: gpu
devices: 1
# bf16-mixed or 16-mixed on GPUs that support them.
precision: 32-true
