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
# # Sweep run: `E` against the swept parameters
#
# Reads a complete run directory of `mjx-musc experiment=sweep` (`docs/sweeps.md`): the
# comparison at every point of a grid of traced parameters, one tidy table `sweep.csv`.
# Shows
#
# 1. the axes, the points and the most accurate method per point;
# 2. `E` (mean, 95 % CI) against each axis, a line per method, the other axes at `AT`;
# 3. mean `E` over two axes as heat maps, per method, absolute and relative to NONE;
# 4. `E` against the number of teachings at one point (`POINT`): how the CIs narrow.
#
# Inputs: `MJX_MUSC_SWEEP_RUN` (the run directory; default the newest complete run in
# `runs/sweep/`), `MJX_MUSC_FIGURES` (default `<run>.analysis/` next to the run). For the
# table of a multirun's jobs (`mjx-musc-collect`), `analysis.read_table` reads its
# `sweep.csv`.

# %%
from mjx_musc import runtime
from mjx_musc.report import analysis

runtime.configure()  # mjx-musc's process-wide settings (docs/design.md §6.5)

RUN_DIR = analysis.run_from_env("MJX_MUSC_SWEEP_RUN", "sweep")
# Values of the other axes on each slice, e.g. {"controller.stiffness": 1e5} (default: base).
AT = {}
N_TEACHINGS = None  # statistics over the first n teachings (None: all)
LIMITER = None  # limiter setting of the heat maps: "off" / "on" (None: the last the run taught)
POINT = 0  # the point of section 4
FIGURES = analysis.figures_dir(RUN_DIR)
print(f"run: {RUN_DIR}\nfigures: {FIGURES}")

# %% [markdown]
# ## 1. Axes, points, best method per point

# %%
run = analysis.load_sweep(RUN_DIR)
n = run.n_teachings if N_TEACHINGS is None else N_TEACHINGS
limiter = LIMITER or ("on" if run.limiter[-1] else "off")
print(f"{len(run.points)} points × {run.n_teachings} teachings (tabulated over "
      f"{run.teaching_counts}) × limiter {['on' if x else 'off' for x in run.limiter]} × "
      f"methods {run.methods}")
for axis, values in run.metrics["axes"].items():
  print(f"  {axis}: {values} (base {run.base[axis]:g})")
print(f"rollout programs compiled: {run.metrics['teaching']['rollout_programs_compiled']}, "
      f"left out: {len(run.metrics['excluded'])} teaching(s)")
best = analysis.select(run.rows, n_teachings=n, rank=1)
print(analysis.format_rows(best, ["point", *run.axes, "limiter", "method", "n", "mean_deg",
                                  "ci95_low_deg", "ci95_high_deg"]))

# %% [markdown]
# ## 2. `E` against each axis

# %%
per_axis = analysis.sweep_axis_figures(run, at=AT, n_teachings=n)
analysis.show(per_axis)
saved = analysis.save_figures(per_axis, FIGURES, prefix="sweep_E_vs_")

# %% [markdown]
# ## 3. Two axes at a time (the first two axes; other axes at `AT`)

# %%
heat = {}
if len(run.axes) >= 2 and run.config.experiment.grid:
  x_axis, y_axis = run.axes[1], run.axes[0]
  heat["E_heatmap"] = analysis.e_heatmap_figure(run, x_axis, y_axis, limiter=limiter, at=AT,
                                                n_teachings=n)
  if "NONE" in run.methods:
    heat["E_heatmap_vs_NONE"] = analysis.e_heatmap_figure(
        run, x_axis, y_axis, limiter=limiter, at=AT, n_teachings=n, relative_to="NONE")
analysis.show(heat)
saved += analysis.save_figures(heat, FIGURES, prefix="sweep_")

# %% [markdown]
# ## 4. The number of teachings

# %%
counts = {"E_vs_n_teachings": analysis.e_vs_teachings_figure(run, POINT)}
analysis.show(counts)
saved += analysis.save_figures(counts, FIGURES, prefix=f"sweep_point{POINT}_")
print("\n".join(str(p) for p in saved))
