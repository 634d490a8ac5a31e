# The MAE a comparison, sweep or task run trains when experiment.mae.checkpoint is null
# (the same settings as configs/experiment/mae.yaml's data and network). Placed at
# experiment.mae by the experiments' defaults lists; override as experiment.mae.<key>.
checkpoint: null     # a trained MAE's checkpoint/ directory; null: train one in this run
# training data and network (as in configs/experiment/mae.yaml) when training:
data:
  n_scenarios: 384     # rollouts of random keyframed motions, pushes and rest phases
  n_keyframes: 50      # 50 x 0.2 s = 10 s per rollout, one (θ, f, l) sample per keyframe
  batch_size: 128      # rollouts per compiled batch
  keyframes_per_target: 5   # a new random target posture every second
  move_keyframes: 2    # keyframes to move the command to the new target
  f_min_range: [15.0, 60.0] # N, per-target co-contraction level
  max_force: 50.0      # N, largest push
  no_force_fraction: 0.25   # share of rollouts without pushes
  n_pushes: 3          # pushes per rollout
  split: [0.8, 0.1, 0.1]    # train / val / test, by rollout
  analytic_samples: 20000   # nominal geometric-model samples added to training (0: none)
network:               # mjx_musc.model.mae.MAEConfig
  hidden_sizes: [256, 256, 256]
  activation: swish
  residual: true
  learning_rate: 0.003
  final_learning_rate_fraction: 0.01
  warmup_steps: 200
  batch_size: 256
  epochs: 60
  weight_decay: 0.0
  grad_clip: 1.0
  masks: [[1, 1, 0], [0, 1, 1], [1, 0, 1], [1, 1, 1]]   # (θ, f, l) given: h_l, EST, h_f, all
  mask_probs: [0.25, 0.25, 0.25, 0.25]
  given_weight: 0.1
  online_learning_rate: 0.0003  # constant rate of the online update
  seed: 0
  history: 0           # k: keyframes of muscle-signal rates the MAE also reads (0: the paper's static MAE)
  direction_memory: 0.0  # ε (m): also read each muscle's direction of its last length change > ε (0: not)
