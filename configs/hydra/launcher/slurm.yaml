# @package hydra.launcher
# Slurm through hydra-submitit-launcher (pip install 'mjx_musc[slurm]'): one Slurm job
# array per sweep, one mjx-musc job per array task on one GPU, e.g.
#   mjx-musc -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment.seed=0,1,2 \
#     hydra.sweep.dir=runs/multirun/seeds
# Run it where the jobs can see the working directory (a shared file system): job <n>
# writes <hydra.sweep.dir>/<n>, submitit's scripts and logs go to hydra.sweep.dir/.submitit
# (<Slurm job id>/*_log.out and .err hold a job's terminal output). The command waits until
# every job ends; an interrupted sweep resumes with the same command + run.resume=true.
# Every key of submitit_slurm can be overridden: hydra.launcher.<key>=<value>, e.g.
# account, qos, constraint, gres, additional_parameters (extra sbatch options).
defaults:
  - submitit_slurm
  - _self_

partition: null         # the GPU partition (sinfo); null: the cluster's default one
timeout_min: 240        # per job; Slurm stops it after that (it then needs resuming)
gpus_per_node: 1        # one GPU per job (jobs never share one)
cpus_per_task: 8        # host threads for XLA compiles and the NumPy/plotting stages
mem_gb: 64              # host memory per job
array_parallelism: 16   # at most this many jobs of the sweep run at once
max_num_timeout: 0      # no automatic requeue after a timeout (rerun with run.resume=true)
# Shell lines sbatch runs before the job starts (the submitting shell's environment is
# passed on, e.g. an activated virtual environment).
setup:
  - export JAX_PLATFORMS=cuda    # fail on a node without a usable GPU instead of using CPU
  # - module load cuda/12.4      # whatever your cluster needs
  # - export MJX_MUSC_JAX_CACHE=/shared/cache/mjx_musc_jax   # compile cache (run.jax_cache_dir)
