# Low-level muscle control (paper §II); schema mjx_musc.sim.params.ControllerConfig.
control_period: 0.008    # s, low-level period (paper 8 ms); a multiple of the MJCF timestep
keyframe_period: 0.2     # s, keyframe spacing of commands (paper 0.2 s)
stiffness: 50000.0       # K of muscle stiffness control, N/m (50 N/mm)
f_bias: 10.0             # N
# Muscle tension limiter (paper eq. 3), constants in the paper's mm/N.
limiter:
  enabled: false
  f_max: 100.0           # N (paper: 100 N in the comparison, 200 N in drawing)
  c_minus_mm: 0.001
  c_plus_mm: 0.003
  c_gain_mm: 2.0
