# Several GPUs (devices) on several nodes (num_nodes), one process per GPU; launch multi-node
# runs with torchrun or SLURM (srun), which Lightning detects.
defaults:
  - default

strategy: ddp
accelerator: gpu
devices: -1
num_nodes: 1
sync_batchnorm: true
