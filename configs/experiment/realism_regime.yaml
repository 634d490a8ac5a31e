# The realism regime (docs/results.md, "The Musashi regime"): the comparison where the body
# has more friction than its model knows — the paper's explanation of EST's error on
# Musashi (§II-B, §IV-B) — limiter off and on, 64 teachings a point, one compiled program.
# Body model (b): the MAE trained at the default realism that LEARNED was trained with
# (docs/runs/beyond_cpu/mae_checkpoint), so LEARNED runs with its own MAE; the points:
#   * friction: tendon friction {2, 10, 20, 40, 60} N × joint friction {0.05, 0.5} N·m
#     (two axes, not one severity: the paper blames the tendons' friction for the drawing
#     failure and EST's error on both, and the two act through different terms — the
#     tendon's on the tensions f that Δl_s and EST read, the joint's on θ alone);
#   * single axes at the default friction: load-cell bias {2, 5} N and elastic degradation
#     {0.1, 0.2} between the MAE's training and its use (the default point is the zero).
# Points are zipped (grid: false), in this order: 10 friction points, then 4 single-axis.
# Body model (a), an MAE trained at each friction point's own realism, is
# experiment=realism_regime_own_mae (one Hydra job per point).
#   mjx-musc experiment=realism_regime backend=c run.dir=docs/runs/realism_regime_cpu/default_mae
#   mjx-musc-regime docs/runs/realism_regime_cpu     # regime.csv/md/png of every job below it
defaults:
  - comparison
  - _self_

kind: sweep
name: realism_regime
n_teachings: 64
teachings: [16]
methods: [ALL, W-HS, W-ES, W-HE, W-H, W-E, W-S, NONE, THETA, ALL-O, W-H-O, W-S-O, ALL-T]
mae:
  checkpoint: docs/runs/beyond_cpu/mae_checkpoint
compensation:
  checkpoint: docs/runs/beyond_cpu/learn_compensation/compensation   # adds LEARNED
video:
  enabled: false
grid: false
axes:
  realism:
    tendon_friction: [2.0, 10.0, 20.0, 40.0, 60.0, 2.0, 10.0, 20.0, 40.0, 60.0, 2.0, 2.0, 2.0, 2.0]
    joint_friction: [0.05, 0.05, 0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 0.5, 0.5, 0.05, 0.05, 0.05, 0.05]
    sensor_bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 5.0, 0.0, 0.0]
    elastic_degradation: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2]
