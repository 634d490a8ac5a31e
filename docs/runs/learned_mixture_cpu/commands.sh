#!/usr/bin/env bash
# The runs of docs/runs/learned_mixture_cpu (issue 34), in order, from the repository root
# (2-core CPU, 2026-12-22; each command's log beside its run directory).
set -euo pipefail
PLANAR=(body.mjcf=tests/assets/planar_arm.xml body.force_site=fingertip 'body.record_sites=[wrist,fingertip]'
        'experiment.motion.waypoints=[[0.3,0.15],[0.3,0.15],[0.6,0.35],[0.35,0.45],[0.7,0.1],[0.3,0.15],[0.3,0.15]]')
# 1. LEARNED on the default mixture (16 conditions x limiter off/on), the default arm's MAE
#    (a first run with the per-row clip at 1.0 was stopped after two epochs:
#    learn_compensation_clip1_stopped.log)
mjx-musc experiment=learn_compensation experiment.mae.checkpoint=docs/runs/beyond_cpu/mae_checkpoint \
  run.dir=docs/runs/learned_mixture_cpu/learn_compensation
# 2. the planar BYO arm: its own MAE (trained in the first run, which also trained a LEARNED
#    with the per-row clip at 1.0, kept as planar_clip1/) and its own LEARNED, the same command
mjx-musc experiment=learn_compensation "${PLANAR[@]}" experiment.training.grad_clip=1.0 \
  run.dir=docs/runs/learned_mixture_cpu/planar_clip1
mjx-musc experiment=learn_compensation "${PLANAR[@]}" \
  experiment.mae.checkpoint=docs/runs/learned_mixture_cpu/planar_clip1/checkpoint \
  run.dir=docs/runs/learned_mixture_cpu/planar_learn_compensation
# 3. held-out evaluation of the default arm's network (ORACLE on 12 teachings of seed 0), in
#    two calls: at K = 10 N/mm the unpushed original engages the limiter (2.2 mm) and the
#    limiter check stops the run (heldout_part1.log), so the rest runs with the limiter-on
#    rows marked instead (run.physics_check=warn: no other condition fails the check)
BEYOND=(--mae docs/runs/beyond_cpu/mae_checkpoint
        --compensation docs/runs/learned_mixture_cpu/learn_compensation/compensation
        --out docs/runs/learned_mixture_cpu/heldout --n-teachings 32 --oracle-teachings 12 --oracle-steps 30)
python experiments/beyond.py "${BEYOND[@]}" --only zero_force,force_scale_2,force_scale_3
python experiments/beyond.py "${BEYOND[@]}" \
  --only soft_k,k_25,short_pushes,other_motion,friction_10,friction_40,heldout run.physics_check=warn
# 4. the planar arm's network on its unseen teachings (seed 0)
python experiments/beyond.py --mae docs/runs/learned_mixture_cpu/planar_clip1/checkpoint \
  --compensation docs/runs/learned_mixture_cpu/planar_learn_compensation/compensation \
  --out docs/runs/learned_mixture_cpu/planar --only heldout --n-teachings 32 --oracle-teachings 0 \
  "${PLANAR[@]}"
# 5. (2026-12-22, later) the same network trained 8 more epochs from its checkpoint (the first
#    run's validation E was still falling at epoch 6), then the held-out evaluation again
#    (run with the checkpoint at /work/runs/learn_continued/compensation, copied here after)
mjx-musc experiment=learn_compensation experiment.mae.checkpoint=docs/runs/beyond_cpu/mae_checkpoint \
  experiment.training.init_from=docs/runs/learned_mixture_cpu/learn_compensation/compensation \
  experiment.training.epochs=8 run.dir=docs/runs/learned_mixture_cpu/learn_continued
BEYOND2=(--mae docs/runs/beyond_cpu/mae_checkpoint
         --compensation docs/runs/learned_mixture_cpu/learn_continued/compensation
         --out docs/runs/learned_mixture_cpu/heldout_continued --n-teachings 32 --oracle-teachings 12 --oracle-steps 30)
python experiments/beyond.py "${BEYOND2[@]}" --only heldout run.physics_check=warn
python experiments/beyond.py "${BEYOND2[@]}" --only zero_force,force_scale_2,force_scale_3
python experiments/beyond.py "${BEYOND2[@]}" \
  --only soft_k,k_25,short_pushes,other_motion,friction_10,friction_40 run.physics_check=warn
# 6. (2026-12-24) more training teachings per condition: the 14-epoch network trained 4 more
#    epochs on 12 teachings per condition and limiter setting (384 rows, 3x), then the
#    held-out evaluation again, the ORACLE rerun (it starts from the best method, LEARNED
#    included); run with the checkpoint at /work/runs/learn_more/compensation, copied here after
mjx-musc experiment=learn_compensation experiment.mae.checkpoint=docs/runs/beyond_cpu/mae_checkpoint \
  experiment.training.init_from=docs/runs/learned_mixture_cpu/learn_continued/compensation \
  experiment.training.epochs=4 experiment.n_teachings=12 run.dir=docs/runs/learned_mixture_cpu/learn_more
BEYOND3=(--mae docs/runs/beyond_cpu/mae_checkpoint
         --compensation docs/runs/learned_mixture_cpu/learn_more/compensation
         --out docs/runs/learned_mixture_cpu/heldout_more --n-teachings 32 --oracle-teachings 12 --oracle-steps 30)
python experiments/beyond.py "${BEYOND3[@]}" --only zero_force,force_scale_2,force_scale_3
python experiments/beyond.py "${BEYOND3[@]}" \
  --only heldout,soft_k,k_25,short_pushes,other_motion,friction_10,friction_40 run.physics_check=warn
