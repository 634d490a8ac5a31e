# The default 5-DOF, 12-muscle arm (mjx_musc/assets/arm.xml); schema mjx_musc.sim.body.BodyConfig.
# mjcf: a packaged model (arm, arm_box, arm_whiteboard) or a path to your own MJCF.
mjcf: arm
# Tendon names that are muscles; null takes every spatial tendon.
muscles: null
# Muscle-unit constants (SI), shared by all muscles.
unit:
  grommet_k1: 15000.0      # N/m
  grommet_k2: 2.0e+07      # N/m^2
  dyneema_k: 200000.0      # N/m
  damping: 50.0            # N*s/m
  motor_time_constant: 0.02  # s
  motor_speed_limit: 0.2   # m/s
  motor_tension_limit: 600.0  # N
# Per-muscle overrides, e.g. {biceps: {grommet_k1: 12000.0}}.
unit_overrides: {}
force_site: hand           # where the simulated human pushes
record_sites: [hand]       # sites whose positions are recorded
contact_geoms: []          # geoms whose contact normal force is recorded
soft_joint_limits: true    # joint ranges as penalty torques in JAX (no constraints)
joint_limit_stiffness: 100.0  # N*m/rad
joint_limit_damping: 2.0      # N*m*s/rad
# {joint: [lo, hi]} degrees for random postures; null: the packaged arm's ranges.
posture_range: null
