# A parameter sweep of the comparison (mjx_musc.runners.sweep; schema
# mjx_musc.runners.sweep.SweepExperimentConfig): every setting of comparison.yaml (motion, pushes,
# methods, limiter settings, body model), plus parameter axes. Each point replays the
# same teachings (same pushes and noise draws) with its own parameter values; all points
# run as one batch through one compiled program. The body model is trained once on the
# base config (or loaded with experiment.mae.checkpoint).
#   mjx-musc experiment=sweep                                   # GPU-sized default
#   mjx-musc experiment=sweep experiment.n_teachings=4 experiment.teachings=[2] \
#     experiment.axes.controller.stiffness=[2.5e4,1e5]          # smaller, for a CPU
#   mjx-musc experiment=sweep '~experiment.axes.controller' \
#     '+experiment.axes.realism.sensor_noise_std=[0,1,2,4]'     # other axes
# Axes that change shapes or the body model (MAE size, training data, motion) are Hydra
# multirun jobs, each job one such sweep:
#   mjx-musc -m experiment=sweep experiment.mae.network.hidden_sizes=[64,64],[256,256,256]
defaults:
  - comparison
  - _self_

kind: sweep
name: sweep
n_teachings: 64
# config key -> values (nested as in the config). Sweepable: controller.stiffness,
# controller.f_bias, controller.limiter.{f_max,c_minus_mm,c_plus_mm,c_gain_mm},
# realism.{joint_friction,joint_friction_velocity,tendon_friction,tendon_friction_velocity,
# sensor_noise_std,sensor_bias,elastic_degradation}, experiment.teaching.force_scale.
axes:
  controller:
    limiter:
      f_max: [60.0, 80.0, 100.0, 150.0]    # N (the limiter acts in teachings with it on)
    stiffness: [2.5e4, 5.0e4, 1.0e5, 2.0e5] # K, N/m
  experiment:
    teaching:
      force_scale: [0.5, 1.0, 1.5, 2.0]   # multiplies the pushes
grid: true             # every combination (4 x 4 x 4 = 64 points); false: values zipped
teachings: [4, 16]     # E also over the first 4 and 16 teachings (and all n_teachings)
