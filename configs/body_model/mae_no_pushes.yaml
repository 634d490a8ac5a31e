# @package experiment
# (B) an MAE trained without pushes (every training rollout force-free): like a robot
# whose body model never saw an external force, as on the paper's Musashi.
body_model: mae
mae:
  checkpoint: null
  data:
    no_force_fraction: 1.0
