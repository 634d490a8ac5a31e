# @package hydra.launcher
# The Slurm path rehearsed on one machine (hydra-submitit-launcher's local executor): every
# job is pickled and runs in its own Python process, all jobs of the sweep at once, e.g.
#   mjx-musc -m hydra/launcher=local experiment=demo experiment.seed=0,1
# Job <n> writes <hydra.sweep.dir>/<n>; its terminal output goes to
# hydra.sweep.dir/.submitit/<id>/<id>_0_log.out (and .err). The default launcher (basic,
# no hydra/launcher=...) runs the jobs one after another in this process instead.
defaults:
  - submitit_local
  - _self_

timeout_min: 60         # per job; submitit stops it after that
gpus_per_node: 0        # 0: jobs see no GPU (CUDA_VISIBLE_DEVICES empty) and run on the CPU
