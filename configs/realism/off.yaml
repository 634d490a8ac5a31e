# Realism off: the master switch zeroes friction, noise, bias and degradation (exact
# tests); the values below are kept so that `realism.enabled=true` restores them.
enabled: false
joint_friction: 0.05            # N*m, smooth Coulomb at every joint
joint_friction_velocity: 0.05   # rad/s, tanh smoothing
tendon_friction: 2.0            # N along every muscle path
tendon_friction_velocity: 0.005 # m/s
sensor_noise_std: 1.0           # N, load-cell noise
sensor_bias: 0.0                # N, load-cell offset (>= 0)
elastic_degradation: 0.0        # fractional loss of elastic-element stiffness
tendon_friction_overrides: {}   # {muscle: N} in place of tendon_friction, e.g. +realism.tendon_friction_overrides.biceps=30
