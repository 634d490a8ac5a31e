# LEARNED (beyond the paper): a compensation network trained end to end through the
# differentiable MJX reproduction on simulated teachings; the teachings of the
# comparison's default seed 0 are not among them. Schema
# mjx_musc.runners.learn_compensation.LearnCompensationExperimentConfig.
#   mjx-musc experiment=learn_compensation experiment.mae.checkpoint=<mae run>/checkpoint
#   mjx-musc experiment.mae.checkpoint=<mae run>/checkpoint \
#     experiment.compensation.checkpoint=<this run>/compensation   # LEARNED rows in a comparison
# Cost: every gradient step is a forward and a backward reproduction of batch_size
# teachings (≈ 1.7 s per teaching of the 14 s motion on a 2-core CPU, once compiled;
# the reverse-mode program compiles for ≈ 3 min): 8 epochs of the 128-row mixture
# ≈ 35 min there.
defaults:
  - mae_training@mae: default
  - _self_

kind: learn_compensation
name: learn_compensation
seed: 1                # training teachings (and an MAE trained in the run)
n_teachings: 4         # training teachings per limiter setting and condition
validation_seed: 2
n_validation: 1        # validation teachings per limiter setting and condition (0: choose on training)
# The training mixture (issue 34): every combination is a condition with its own pushes
# (seed + 1000·c), 4 × 2 × 2 = 16 conditions × 2 limiter settings × 4 teachings = 128
# training rows. Held out on purpose (experiments/beyond.py): force × 3, K = 25 N/mm,
# tendon friction 10 and 40 N. null: the run's own settings only.
conditions:
  experiment:
    teaching:
      force_scale: [0.0, 0.5, 1.0, 2.0]
  controller:
    stiffness: [5.0e4, 1.0e4]          # K = 50 and 10 N/mm
  realism:
    tendon_friction: [2.0, 20.0]       # N: the realism regime's default and its 20 N point
limiter: [false, true]
body_model: mae        # mae: trained or loaded (use the comparison runs' MAE); exact
excluded_muscles: []
batch_size: 4096       # rollouts per compiled call (teachings, validation)
time_chunk: null
motion:                # the comparison's original motion
  duration: 14.0
  waypoints:
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.5, 0.85, 0.9, 0.5, 0.3]
    - [0.3, 0.95, 0.6, 0.95, 0.3]
    - [0.65, 0.9, 0.95, 0.3, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
  times: [0.0, 1.0, 4.0, 7.0, 10.0, 13.0, 14.0]
teaching:              # the comparison's pushes
  max_force: 40.0
  n_pushes: 3
  push_duration: [1.5, 4.0]
  push_bandwidth: 1.0
  force_scale: 1.0
ctrl:
  f_min: 20.0
  iterations: 400
  reg: 1.0e-08
network:               # mjx_musc.protocol.learned.LearnedNetworkConfig
  hidden_sizes: [128, 128]
  window: 2            # keyframes each side of t the network reads
  base: ALL-O          # Δl = Δl_base + network (ALL-O, ALL or NONE)
  output_scale_mm: 1.0
  bound_fraction: 0.5  # |correction| < 0.5·|Δl_base| + bound_floor_mm (null: unbounded)
  bound_floor_mm: 2.0
  seed: 0
training:              # mjx_musc.protocol.learned_training.LearnedTrainingConfig
  epochs: 6
  batch_size: 8        # teachings per gradient step
  learning_rate: 3.0e-03
  final_learning_rate_fraction: 0.1
  weight_decay: 1.0e-04
  grad_clip: 0.1        # per teaching (each row's gradient norm; the informative ones are 0.02-0.07)
  seed: 0
  init_from: null       # compensation/ of an earlier run: go on training it (null: a fresh network)
