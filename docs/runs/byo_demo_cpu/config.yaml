body:
  mjcf: tests/assets/planar_arm.xml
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
  force_site: fingertip
  record_sites:
  - wrist
  - fingertip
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
  dir: /tmp/byo_demo
  root: runs
  jax_cache_dir: /tmp/byo_cache
  resume: false
experiment:
  kind: demo
  name: demo
  n_scenarios: 8
  n_keyframes: 50
  max_force: 50.0
  n_pushes: 2
  push_duration:
  - 0.5
  - 2.0
  push_bandwidth: 1.0
  force_scale: 1.0
  f_min: 20.0
  seed: 0
  n_plot: 4
