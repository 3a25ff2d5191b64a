# Run from the repository root (python -m ...). UAVLOC_ROOT overrides it.
root_dir: ${oc.env:UAVLOC_ROOT,${hydra:runtime.cwd}}
# Generated and converted data sets.
data_dir: ${paths.root_dir}/data
# The read-only real samples beside the checkout.
shared_data_dir: ${paths.root_dir}/../shared/data
log_dir: ${paths.root_dir}/logs
# This run's folder: checkpoints/, tensorboard/, metrics.json, plots/.
output_dir: ${hydra:runtime.output_dir}
