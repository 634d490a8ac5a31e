#!/bin/bash
# The ORACLE (issue 33 item 2) at three points of the realism regime: default, 20 N of tendon
# friction, the highest (60 N, 0.5 N·m). 8 teachings, limiter off, 10 Adam steps from the
# best method; the default MAE and LEARNED of docs/runs/beyond_cpu; C rollouts (the descent
# runs through the MJX reproduction). Run from the project root.
set -euo pipefail
for spec in highest:60:0.5 tendon20:20:0.05 default:2:0.05; do
  IFS=: read name tf jf <<< "$spec"
  mjx-musc backend=c 'experiment.methods=[ALL,W-HS,W-ES,W-HE,W-H,W-E,W-S,NONE,THETA,ALL-O,W-H-O,W-S-O,ALL-T]' \
    experiment.mae.checkpoint=docs/runs/beyond_cpu/mae_checkpoint \
    experiment.compensation.checkpoint=docs/runs/beyond_cpu/learn_compensation/compensation \
    experiment.n_teachings=8 experiment.oracle.enabled=true experiment.oracle.n_teachings=8 \
    experiment.oracle.steps=10 'experiment.limiter=[false]' experiment.video.enabled=false \
    realism.tendon_friction=$tf realism.joint_friction=$jf run.resume=true \
    run.dir=docs/runs/realism_regime_cpu/oracle_$name
done
