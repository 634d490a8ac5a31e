# The regime study (docs/results.md, "Where the paper's method wins"): the comparison at
# every teaching magnitude × stiffness-control K, limiter off and on, for one body model
# per Hydra job (configs/body_model/). Each point replays the same teachings; E, the ratio
# CIs and the mean teaching deviation D per point go to sweep.csv (body_model column).
# A sweep (schema mjx_musc.runners.sweep.SweepExperimentConfig) whose axes replace the sweep's.
#   mjx-musc -m experiment=regime body_model=mae_pushes,mae_no_pushes,exact    # CPU: ~1.5 h
#   mjx-musc -m experiment=regime body_model=mae_pushes,mae_no_pushes,exact \
#     experiment.n_teachings=256                                               # a GPU
defaults:
  - comparison
  - _self_

kind: sweep
name: regime
n_teachings: 64
axes:
  controller:
    stiffness: [5.0e4, 1.0e4]                # K, N/m: the default and a soft control
  experiment:
    teaching:
      force_scale: [0.0, 0.5, 1.0, 2.0, 4.0] # multiplies the pushes (max_force 40 N)
grid: true
teachings: [16]
