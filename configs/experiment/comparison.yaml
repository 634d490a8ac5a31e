# The paper's comparison experiment (§IV-B), the main job of `mjx-musc`: one 14 s original
# motion over shoulder and elbow, N random teachings (a simulated human pushes while the
# motion plays; limiter off and on), every compensation method reproduces every teaching,
# E = mean_t ||θ_data − θ_rep||₂ (deg) with 95 % CIs. Schema
# mjx_musc.runners.comparison.ComparisonExperimentConfig.
#   mjx-musc                                             # CPU default (trains the MAE)
#   mjx-musc experiment.n_teachings=4096 experiment.batch_size=16384    # GPU, paper scale
#   mjx-musc experiment.mae.checkpoint=runs/comparison/<timestamp>/checkpoint
defaults:
  - mae_training@mae: default
  - _self_

kind: comparison
name: comparison       # runs go to <run.root>/<name>/<timestamp>
seed: 0
n_teachings: 16        # random teachings (CPU default; 4096 on a GPU), each taught off and on
# The paper's nine. Each muscle-based one also has an -O twin (ALL-O, W-HS-O, W-H-O, ...):
# its terms relative to the measured unpushed original instead of CTRL's f_ref, and a -T
# twin (ALL-T, ...): relative to CTRL's tensions at the taught posture θ_est.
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
oracle:                # Δl by gradient descent through the MJX reproduction on the hidden
                       # θ_data: the lower bound of muscle-length replay (mjx_musc.protocol.oracle)
  enabled: false       # costly: a forward + backward rollout per step and teaching
  n_teachings: 4       # the first K teachings of each limiter setting
  steps: 30            # Adam steps
  learning_rate_mm: 0.05
  batch_size: 64       # reproductions per compiled descent call
  state_dir: null      # a directory: the descent's state saved each step, resumed on a rerun
demonstrations:        # multi-demonstration reproduction (mjx_musc.protocol.demonstrations)
  enabled: false
  n_corrections: 8     # the first of the run's pushes, each the intended correction
  counts: [1, 2, 4, 8] # demonstrations combined (averaged terms), nested
  methods: [ALL, NONE, THETA]
  limiter: false       # limiter setting of the demonstrations
  force_jitter: 0.15   # relative sd of a demonstration's push force
  direction_jitter_deg: 10.0
  timing_jitter: 0.1   # s, sd of the push start
compensation:          # LEARNED, the compensation network (experiment=learn_compensation)
  checkpoint: null     # <learn_compensation run>/compensation: adds LEARNED to the methods
  fallback_margin: 0.1 # keyframes whose features leave the training range (widened by this
                       # share of its width) send ALL-O's Δl instead (null: never)
video:                 # one teaching rendered: original | teaching (force arrow) | methods
  enabled: true        # skipped with a message where no OpenGL backend is available
  methods: null        # null: ALL, THETA, NONE (those in the run)
  teaching: null       # null: plot_teaching
  limiter: null        # null: the last of experiment.limiter
  width: 240           # pixels per panel
  height: 180
  camera: null         # null: a free camera (azimuth/elevation deg) framing the arm
  azimuth: 120.0
  elevation: -15.0
  distance: null       # m; null: framed from the body's bounding box over the video
  fps: 24
  png_frames: false    # also every frame as PNG (always where no MP4 writer is installed)
  force_scale_m_per_n: 0.01   # the force arrow's length per newton
