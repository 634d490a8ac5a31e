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
  tendon_friction: 2.0
  tendon_friction_velocity: 0.005
  sensor_noise_std: 1.0
  sensor_bias: 0.0
  elastic_degradation: 0.0
run:
  dir: /tmp/mae_s10
  root: runs
  jax_cache_dir: ~/.cache/mjx_musc/jax
  resume: false
  physics_check: fail
backend: auto
experiment:
  kind: mae
  name: mae
  seed: 0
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
  ctrl:
    n_postures: 100
    f_min: 20.0
    iterations: 400
    reg: 1.0e-06
    move_keyframes: 2
    settle_keyframes: 15
  online:
    enabled: true
    methods:
    - elastic
    - full
    elastic_degradation: 0.8
    fault_muscle: biceps
    fault_softening: 0.4
    n_scenarios: 96
    n_keyframes: 50
    curve:
    - 8
    - 16
    - 32
    - 48
    knot_spacing: 10.0
    smoothness: 0.01
    steps: 1500
    replay_fraction: 0.5
  n_plot: 4
