#!/bin/bash
# The drawing task with extra friction on the two monoarticular elbow muscles (paper §IV-D:
# "the large friction in the elbow muscles"), C rollouts, 32 variations; run from the
# project root. The first run trains the MAE at the default realism (2 N on every tendon);
# the others reuse it (a body model that never saw the elbow friction).
set -euo pipefail
common=(experiment=drawing backend=c experiment.n_variations=32
        'experiment.methods=[ALL,ALL-O,ALL-T,NONE,THETA]' experiment.video.enabled=false
        run.resume=true)
mjx-musc "${common[@]}" run.dir=docs/runs/drawing_friction_cpu/no_friction
for mu in 20 60; do
  mjx-musc "${common[@]}" experiment.mae.checkpoint=docs/runs/drawing_friction_cpu/no_friction/checkpoint \
    +realism.tendon_friction_overrides.brachialis=$mu +realism.tendon_friction_overrides.triceps_lat=$mu \
    run.dir=docs/runs/drawing_friction_cpu/elbow_$mu
done
