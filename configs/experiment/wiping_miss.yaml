# Box wiping, the paper's failure case (§IV-C): the box stands farther than the robot
# planned (as a body-model or pose error would make it), so the original leaves the
# vertical face and the teacher presses the hand onto it. Everything else is
# experiment=wiping. Schema mjx_musc.runners.tasks.TaskExperimentConfig.
#   mjx-musc experiment=wiping_miss                                   # CPU (docs/runs/wiping_cpu)
#   mjx-musc experiment=wiping_miss experiment.n_variations=1024 experiment.batch_size=16384
#
# The offset is a scenario choice made from the original's contact against the box's
# offset dx (farther than planned, mm), never from the methods. The plan puts the hand
# 4 mm into the nominal face. Measured with this preset's MAE (trained in the run,
# seed 0) in a pilot centred 20 mm farther (dx uniform in [5, 35], 64 variations): the
# original's contact fraction falls monotonically through 0.5 at dx ~6 mm (0.50 at 6.1,
# 0.40 at 6.6, 0 from 9.5 on), while the teacher at the default stiffness no longer gets
# the hand onto the face in many variations beyond ~20 mm (teaching contact < 0.5 in
# 13 of the 64, 12 of them at dx > 20 mm). Centred 16 mm farther with the default
# half-width (15 mm), dx is uniform in [1, 31] mm: by that crossing 53 of the same 64
# draws lie beyond it (share 0.83, >= 0.75 with a margin of 5 variations), the far end
# stays nearer the teacher's reach, and ~11 originals still touch (their path error is
# the check of the plan). Measured in the run (docs/runs/wiping_cpu, metrics.json
# summary): the original misses in 58 of 64 (original_misses_share 0.91; its contact
# crosses 0.5 at dx ~5 mm, a little nearer than the pilot's bound), the teaching touches
# in 50 of those 58 (its 8 misses all at dx > 22 mm), the 6 touching originals are
# 16.2 mm [12.3, 20.1] from the taught path.
defaults:
  - wiping
  - _self_

name: wiping_miss
n_variations: 64
variation:
  position: [0.015, 0.01, 0.01]     # m, the default half-widths (the same draws, moved)
  position_center: [0.016, 0.0, 0.0] # m, world axes: the box 16 mm farther than planned
  yaw_deg: 2.0
