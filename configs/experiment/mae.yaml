# Musculoskeletal AutoEncoder: collect (θ, f, l) from batched rollouts, train the MAE,
# measure EST / h_l on held-out rollouts, close the loop with CTRL, and update the MAE
# online after the elastic elements degrade. Schema mjx_musc.runners.mae.MAEExperimentConfig.
#   mjx-musc experiment=mae
#   mjx-musc experiment=mae experiment.network.epochs=100 experiment.data.n_scenarios=1024
kind: mae
name: mae              # runs go to <run.root>/<name>/<timestamp>
seed: 0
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
ctrl:
  n_postures: 100      # random reachable targets θ_ref
  f_min: 20.0          # N, lower bound of the tension solve
  iterations: 400      # projected-gradient iterations
  reg: 1.0e-06         # λ of ‖f‖²
  move_keyframes: 2    # from a random start posture to l_ref
  settle_keyframes: 15 # 3 s of settling before θ is measured
online:                # the arm changes, the MAE is updated from the changed arm's rollouts
  enabled: true
  methods: [elastic, full]  # the first is the update; the others are measured beside it
  elastic_degradation: 0.8  # change 1: every elastic element loses 80 % of its stiffness (docs/mae.md: the least loss at which CTRL errs 1.5× the nominal arm)
  fault_muscle: biceps      # change 2: this muscle's element alone ... (null: no change 2)
  fault_softening: 0.4      # ... loses 40 %
  n_scenarios: 96      # rollouts of each changed arm: half update, half test
  n_keyframes: 50
  curve: [8, 16, 32, 48]  # update rollouts of the curve (the last is the update)
  knot_spacing: 10.0   # elastic: N between the knots of a(f)
  smoothness: 0.01     # elastic: weight of a(f)'s second differences
  steps: 1500          # full: gradient steps
  replay_fraction: 0.5 # full: share of each minibatch replayed from the original training rollouts
  # (full: learning rate network.online_learning_rate)
n_plot: 4              # closed-loop targets drawn in ctrl_joint_angles.png
