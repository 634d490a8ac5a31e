body:
  mjcf: arm
  muscles: null
  unit:
    grommet_k1: 15000.0
    grommet_k2: 20000000.0
    dyneema_k: 200000.0
    damping: 50.0
    motor_time_constant: 0.02
    motor_speed_limit: 0.2
    motor_tension_limit: 600.0
  unit_overrides: {}
  force_site: hand
  record_sites:
  - hand
  contact_geoms: []
  soft_joint_limits: true
  joint_limit_stiffness: 100.0
  joint_limit_damping: 2.0
  posture_range: null
controller:
  control_period: 0.008
  keyframe_period: 0.2
  stiffness: 50000.0
  f_bias: 10.0
  limiter:
    enabled: false
    f_max: 100.0
    c_minus_mm: 0.001
    c_plus_mm: 0.003
    c_gain_mm: 2.0
realism:
  enabled: true
  joint_friction: 0.05
  joint_friction_velocity: 0.05
  tendon_friction: 10.0
  tendon_friction_velocity: 0.005
  sensor_noise_std: 1.0
  sensor_bias: 0.0
  elastic_degradation: 0.0
  tendon_friction_overrides: {}
run:
  dir: /work/main/docs/runs/learned_mixture_cpu/heldout_continued_same_machine/friction_10
  root: runs
  jax_cache_dir: ~/.cache/mjx_musc/jax
  resume: true
  physics_check: warn
backend: auto
experiment:
  kind: comparison
  name: beyond_friction_10
  seed: 0
  n_teachings: 32
  methods:
  - ALL
  - W-HS
  - W-ES
  - W-HE
  - W-H
  - W-E
  - W-S
  - NONE
  - THETA
  - ALL-O
  - ALL-T
  limiter:
  - false
  - true
  body_model: mae
  excluded_muscles: []
  batch_size: 4096
  time_chunk: null
  plot_teaching: 0
  motion:
    duration: 14.0
    waypoints:
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.5
      - 0.85
      - 0.9
      - 0.5
      - 0.3
    - - 0.3
      - 0.95
      - 0.6
      - 0.95
      - 0.3
    - - 0.65
      - 0.9
      - 0.95
      - 0.3
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    times:
    - 0.0
    - 1.0
    - 4.0
    - 7.0
    - 10.0
    - 13.0
    - 14.0
  teaching:
    max_force: 40.0
    n_pushes: 3
    push_duration:
    - 1.5
    - 4.0
    push_bandwidth: 1.0
    force_scale: 1.0
  ctrl:
    f_min: 20.0
    iterations: 400
    reg: 1.0e-08
  mae:
    checkpoint: docs/runs/beyond_cpu/mae_checkpoint
    data:
      n_scenarios: 384
      n_keyframes: 50
      batch_size: 128
      keyframes_per_target: 5
      move_keyframes: 2
      f_min_range:
      - 15.0
      - 60.0
      max_force: 50.0
      no_force_fraction: 0.25
      n_pushes: 3
      split:
      - 0.8
      - 0.1
      - 0.1
      analytic_samples: 20000
    network:
      hidden_sizes:
      - 256
      - 256
      - 256
      activation: swish
      residual: true
      learning_rate: 0.003
      final_learning_rate_fraction: 0.01
      warmup_steps: 200
      batch_size: 256
      epochs: 60
      weight_decay: 0.0
      grad_clip: 1.0
      masks:
      - - 1
        - 1
        - 0
      - - 0
        - 1
        - 1
      - - 1
        - 0
        - 1
      - - 1
        - 1
        - 1
      mask_probs:
      - 0.25
      - 0.25
      - 0.25
      - 0.25
      given_weight: 0.1
      online_learning_rate: 0.0003
      seed: 0
      history: 0
      direction_memory: 0.0
  oracle:
    enabled: false
    n_teachings: 4
    steps: 30
    learning_rate_mm: 0.05
    batch_size: 64
    state_dir: null
  demonstrations:
    enabled: false
    n_corrections: 8
    counts:
    - 1
    - 2
    - 4
    - 8
    methods:
    - ALL
    - NONE
    - THETA
    limiter: false
    force_jitter: 0.15
    direction_jitter_deg: 10.0
    timing_jitter: 0.1
  compensation:
    checkpoint: docs/runs/learned_mixture_cpu/learn_continued/compensation
    fallback_margin: 0.1
  video:
    enabled: false
    methods: null
    width: 240
    height: 180
    camera: null
    azimuth: 120.0
    elevation: -15.0
    distance: null
    fps: 24
    png_frames: false
    teaching: null
    limiter: null
    force_scale_m_per_n: 0.01
