# The paper's comparison experiment (§IV-B), the main job of `mjx-musc`: one 14 s original
# motion over shoulder and elbow, N random teachings (a simulated human pushes while the
# motion plays; limiter off and on), every compensation method reproduces every teaching,
# E = mean_t ||θ_data − θ_rep||₂ (deg) with 95 % CIs. Schema
# mjx_musc.config.ComparisonExperimentConfig.
#   mjx-musc                                             # CPU default (trains the MAE)
#   mjx-musc experiment.n_teachings=4096 experiment.batch_size=16384    # GPU, paper scale
#   mjx-musc experiment.mae.checkpoint=runs/comparison/<timestamp>/checkpoint
kind: comparison
name: comparison       # runs go to <run.root>/<name>/<timestamp>
seed: 0
n_teachings: 16        # random teachings (CPU default; 4096 on a GPU), each taught off and on
methods: [ALL, W-HS, W-ES, W-HE, W-H, W-E, W-S, NONE, THETA]
limiter: [false, true] # teaching with the tension limiter off / on (f_max: controller.limiter)
body_model: mae        # mae: the trained MAE; exact: the nominal analytic body
excluded_muscles: []   # muscles left out of the compensation (Δl = 0), e.g. [biceps]
batch_size: 4096       # rollouts per compiled call
time_chunk: null       # keyframes per rollout segment (null: whole motion; set for long motions)
plot_teaching: 0       # the teaching drawn in the single-teaching figures
motion:
  duration: 14.0       # s: 70 keyframes of 0.2 s
  # postures as fractions of each joint's posture range (0: low, 1: high), joints
  # shoulder_flex, shoulder_abd, shoulder_rot, elbow_flex, forearm_rot of the default arm;
  # minimum-jerk between waypoints. CTRL's tensions stay below f_max = 100 N on this path
  # (max 84 N with the exact model), so the limiter acts only when the arm is pushed.
  waypoints:
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.5, 0.85, 0.9, 0.5, 0.3]
    - [0.3, 0.95, 0.6, 0.95, 0.3]
    - [0.65, 0.9, 0.95, 0.3, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
    - [0.15, 0.85, 0.75, 0.85, 0.3]
  times: [0.0, 1.0, 4.0, 7.0, 10.0, 13.0, 14.0]
teaching:              # random smooth pushes at the hand, one draw per teaching
  max_force: 40.0      # N, mean force norm uniform in [0, max_force], random direction
  n_pushes: 3
  push_duration: [1.5, 4.0]   # s
  push_bandwidth: 1.0  # Hz, wobble
  force_scale: 1.0     # multiplies every push (traced: a sweep axis)
ctrl:                  # CTRL's tension solve (original motion and THETA)
  f_min: 20.0          # N
  iterations: 400
  reg: 1.0e-08         # small: f_ref must balance gravity (see CtrlSolveConfig)
mae:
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
  network:               # mjx_musc.mae.MAEConfig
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
