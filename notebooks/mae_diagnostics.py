# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: -all
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # MAE diagnostics: the estimation error over the workspace
#
# Loads the Musculoskeletal AutoEncoder a run trained (its `checkpoint/`) or used
# (`experiment.mae.checkpoint`), with the run's body and simulated hardware, and measures
# its derived functions (`docs/mae.md`) against the exact body:
#
# * EST `h_θ(f, l)` — the joint angles estimated from tensions and lengths;
# * `h_l(θ, f)` — the muscle lengths CTRL commands; `h_f(θ, l)` — the tensions.
#
# The truth at a posture is the body holding it at rest: exact-model CTRL tensions that
# balance gravity (co-contraction `F_MIN`) and the motor-side lengths at those tensions,
# `l = L(θ) − g⁻¹(f)` (`mae_analysis.static_samples`, through
# `scenarios.batch_posture_commands`). Sections:
#
# 1. the checkpoint and its training curves;
# 2. heat maps over two joints at a time (`JOINT_PAIRS`; other joints at `AT`, default
#    mid-range), the training postures as dots;
# 3. a random sample across the whole posture range: the errors against each joint;
# 4. the run's held-out rollouts (`data_test.npz`, as `experiment=mae` evaluates):
#    dynamics, pushes, friction and noise included.
#
# Inputs: `MJX_MUSC_MAE_RUN` (a comparison, sweep or MAE run directory, or a checkpoint;
# default the newest complete `runs/comparison/` run with a `checkpoint/`),
# `MJX_MUSC_FIGURES` (default `<run>.analysis/`), `MJX_MUSC_JAX_CACHE` (the compilation
# cache, as for `mjx-musc`).

# %%
import os

import jax

from mjx_musc import runtime

# Full-precision float32 matmuls, the compilation cache, a quiet mujoco.mjx import: the
# process-wide settings of mjx-musc (docs/design.md §6.5), before anything is computed.
runtime.configure(jax_cache_dir=os.environ.get("MJX_MUSC_JAX_CACHE", "~/.cache/mjx_musc/jax"))

from mjx_musc.model import datasets, mae, scenarios  # noqa: E402
from mjx_musc.report import analysis, mae_analysis  # noqa: E402
from mjx_musc.runners import mae as mae_experiment  # noqa: E402
from mjx_musc.sim import rollouts  # noqa: E402

RUN_DIR = analysis.run_from_env("MJX_MUSC_MAE_RUN", "comparison", require=["checkpoint"])
JOINT_PAIRS = [("shoulder_flex", "elbow_flex"), ("shoulder_abd", "shoulder_rot")]  # (x, y)
GRID = 21  # grid points per joint
AT = {}  # the other joints, fractions of their posture range, e.g. {"elbow_flex": 0.8}
F_MIN = 20.0  # co-contraction of the held postures, N
N_RANDOM = 512  # random postures of section 3
SEED = 0
# Where the held postures' exact commands are computed: C MuJoCo in float64 on a CPU (no
# XLA compile), MJX on a GPU — the rollouts' `backend=auto` rule.
BACKEND = rollouts.resolve_backend("auto")
FIGURES = analysis.figures_dir(RUN_DIR)
print(f"run: {RUN_DIR}\nfigures: {FIGURES}")

# %% [markdown]
# ## 1. The checkpoint

# %%
m = mae_analysis.load_run_mae(RUN_DIR)
model, body = m.model, m.body
cfg = model.config
print(f"checkpoint: {m.checkpoint}")
print(f"MAE {cfg.hidden_sizes} {cfg.activation}, residual {cfg.residual}; {model.n_joints} "
      f"joints, {model.n_muscles} muscles; trained {cfg.epochs} epochs")
run_dir = m.checkpoint.parent  # the run that trained it
figs = {}
if (run_dir / "loss_curves.csv").is_file():
  figs["loss_curves"] = mae_experiment.loss_curve_figure(
      analysis.read_table(run_dir / "loss_curves.csv"), title=f"MAE training ({run_dir.name})")
analysis.show(figs)
saved = analysis.save_figures(figs, FIGURES, prefix="mae_")

# %% [markdown]
# ## 2. Two joints at a time
#
# EST `‖h_θ(f, l) − θ‖` (deg), mean `|h_l(θ, f) − l|` (mm) and mean `|h_f(θ, l) − f|` (N)
# on a `GRID × GRID` grid over the two joints' posture range. White dots: the postures of
# the MAE's training rollouts (`data_train.npz` of the run that trained it), projected.

# %%
train = (datasets.load_dataset(run_dir / "data_train.npz")
         if (run_dir / "data_train.npz").is_file() else None)
grids = {}
for jx, jy in JOINT_PAIRS:
  grid = mae_analysis.workspace_grid(model, body, m.params, (jx, jy), GRID, at=AT, f_min=F_MIN,
                                     backend=BACKEND)
  grids[f"{jx}_{jy}"] = grid
  s = grid.errors.summary()
  print(f"{jx} × {jy}: EST {s['est_norm_mean_deg']:.2f}° mean norm "
        f"(max {grid.est_map.max():.2f}°), h_l {s['h_l_mean_mm']:.3f} mm, "
        f"h_f {s['h_f_mean_N']:.2f} N")
heat = {f"workspace_{k}": mae_analysis.workspace_figure(
    g, samples=None if train is None else train.theta) for k, g in grids.items()}
analysis.show(heat)
saved += analysis.save_figures(heat, FIGURES, prefix="mae_")

# %% [markdown]
# ## 3. Random postures across the posture range
#
# `N_RANDOM` postures uniform in the body's posture range, held at rest; the summary in
# the units of `mae.evaluate`, and the EST error against each joint angle.

# %%
thetas = scenarios.random_postures(jax.random.PRNGKey(SEED), body, N_RANDOM)
held = mae_analysis.static_samples(body, m.params, thetas, f_min=F_MIN, backend=BACKEND)
random_errors = mae_analysis.mae_errors(model, held)
ev = mae.evaluate(model, held)
print({k: round(v, 3) for k, v in random_errors.summary().items()})
print("EST per joint (mean / p95 deg):", {j: (round(v["mean_deg"], 2), round(v["p95_deg"], 2))
                                          for j, v in ev["est_per_joint"].items()})
by_joint = {"est_by_joint_random": mae_analysis.error_by_joint_figure(
    random_errors, body.spec.joint_names,
    title=f"EST error of {N_RANDOM} random held postures against each joint angle")}
analysis.show(by_joint)
saved += analysis.save_figures(by_joint, FIGURES, prefix="mae_")

# %% [markdown]
# ## 4. The run's held-out rollouts
#
# The test split of the MAE's own training data (other rollouts than it trained on):
# moving, pushed, with friction and load-cell noise — what `metrics.json` reports as
# `mae.test`.

# %%
if (run_dir / "data_test.npz").is_file():
  test = datasets.load_dataset(run_dir / "data_test.npz")
  test_errors = mae_analysis.mae_errors(model, test)
  print({k: round(v, 3) for k, v in test_errors.summary().items()})
  held_out = {"est_by_joint_test": mae_analysis.error_by_joint_figure(
      test_errors, body.spec.joint_names,
      title=f"EST error on {len(test)} held-out rollout samples against each joint angle")}
  analysis.show(held_out)
  saved += analysis.save_figures(held_out, FIGURES, prefix="mae_")
else:
  print(f"{run_dir}: no data_test.npz (the checkpoint was not trained in a run)")
print("\n".join(str(p) for p in saved))
