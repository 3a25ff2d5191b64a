# DDP on CPU with gloo: what the tests use to check distributed training without a GPU.
defaults:
  - default

strategy: ddp
accelerator: cpu
devices: 2
num_nodes: 1
# SyncBatchNorm needs GPUs; on CPU each rank keeps its own statistics (DDP broadcasts rank 0's buffers).
sync_batchnorm: false
