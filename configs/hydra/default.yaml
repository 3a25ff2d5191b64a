# Deterministic run folders, so that ckpt_path=last finds the run again.
run:
  dir: ${paths.log_dir}/${task_name}/${run_name}
sweep:
  dir: ${paths.log_dir}/${task_name}/${run_name}_multirun
  subdir: ${hydra.job.num}
job:
  chdir: false
