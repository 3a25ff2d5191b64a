# DDP on CPU with gloo: what the tests use to check distributed training without a GPU.
defaults:
  - default

strategy: ddp
accelerator: cpu
devices: 2
num_nodes: 1
sync_batchnorm: true
