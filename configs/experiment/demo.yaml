# Simulation demo: random reachable postures held while random smooth pushes act on the
# hand; schema mjx_musc.runners.demo.DemoExperimentConfig. Defaults run in about a minute on a
# 2-core CPU (most of it JAX compilation).
kind: demo             # which experiment runs (schema and run function)
name: demo             # runs go to <run.root>/<name>/<timestamp>
n_scenarios: 8         # B, simulated as one batch
n_keyframes: 50        # T; 50 x 0.2 s = 10 s per scenario
max_force: 50.0        # N, largest mean force of a push
n_pushes: 2            # pushes per scenario
push_duration: [0.5, 2.0]  # s, [shortest, longest]
push_bandwidth: 1.0    # Hz, highest wobble frequency
force_scale: 1.0       # multiplies every push
f_min: 20.0            # N, lowest tension of the holding commands
seed: 0
n_plot: 4              # scenarios drawn in the figures
