body:
  mjcf: arm_whiteboard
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
  force_site: pen_tip
  record_sites:
  - hand
  - pen_tip
  contact_geoms:
  - whiteboard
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
  tendon_friction_overrides: {}
run:
  dir: docs/runs/drawing_friction_cpu/no_friction
  root: runs
  jax_cache_dir: ~/.cache/mjx_musc/jax
  resume: true
  physics_check: fail
backend: c
experiment:
  kind: drawing
  name: drawing
  seed: 0
  n_variations: 32
  methods:
  - ALL
  - ALL-O
  - ALL-T
  - NONE
  - THETA
  masked_methods:
  - ALL
  masked_muscles:
  - brachialis
  - triceps_lat
  excluded_muscles: []
  limiter: true
  f_max: 200.0
  body_model: mae
  batch_size: 4096
  object: whiteboard
  window:
  - 1.6
  - 11.4
  contact_threshold: 0.5
  plot_variation: 0
  path:
    duration: 13.0
    waypoints:
    - - -0.05
      - -0.04
      - -0.04
    - - -0.007
      - -0.04
      - -0.04
    - - -0.007
      - 0.04
      - -0.04
    - - -0.007
      - 0.04
      - 0.04
    - - -0.007
      - -0.04
      - 0.04
    - - -0.007
      - -0.04
      - -0.04
    - - -0.05
      - -0.04
      - -0.04
    - - -0.05
      - -0.04
      - -0.04
    times:
    - 0.0
    - 1.5
    - 4.0
    - 6.5
    - 9.0
    - 11.5
    - 12.5
    - 13.0
  ik:
    sites:
    - pen_tip
    - hand
    offsets:
    - - 0.0
      - 0.0
      - 0.0
    - - -0.126
      - 0.0
      - 0.0
    weights:
    - 1.0
    - 0.2
    tolerance:
    - 0.003
    - 0.08
    rest: null
    damping: 0.02
    rest_gain: 0.05
    iterations: 60
  guide:
    shape: circle
    hold:
    - 1.5
    - 11.5
    normal:
    - 1.0
    - 0.0
    - 0.0
    depth:
    - 0.005
    - 0.015
    stiffness:
    - 2000.0
    - 4000.0
    damping: 30.0
    max_force: 80.0
    center:
    - -0.01
    - 0.0
    - 0.0
    radius: 0.04
    axes:
    - - 0.0
      - 1.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.0
    start_angle_deg: -135.0
  variation:
    position:
    - 0.01
    - 0.01
    - 0.01
    position_center:
    - 0.0
    - 0.0
    - 0.0
    yaw_deg: 2.0
  video:
    enabled: false
    methods:
    - ALL
    - ALL-mask
    width: 480
    height: 360
    camera: null
    azimuth: 60.0
    elevation: -20.0
    distance: 1.5
    fps: 24
    png_frames: false
    variation: 0
  ctrl:
    f_min: 20.0
    iterations: 400
    reg: 1.0e-08
  mae:
    checkpoint: null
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
