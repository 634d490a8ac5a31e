# @package experiment
# (A) an MAE trained with pushes covering the largest teaching force of the regime study
# (experiment.teaching.max_force 40 N × force_scale 4 = 160 N): the body model has seen
# every external force it will be taught with.
body_model: mae
mae:
  checkpoint: null
  data:
    max_force: 160.0
    no_force_fraction: 0.25
