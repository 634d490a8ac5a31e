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
# # Comparison run: the paper's figures, and one teaching in detail
#
# Reads a complete run directory of the comparison experiment (`mjx-musc`, the default
# `experiment=comparison`; paper §IV-B, `docs/results.md`) and
#
# 1. prints the run's `E` table, rankings and diagnostics;
# 2. redraws the paper's figures from the saved arrays: `E` per method with 95 % CIs
#    (limiter off and on), `|θ_data − θ_rep|` over time, and the joint angles of one
#    teaching (original vs teaching vs reproductions);
# 3. inspects one teaching (`TEACHING`) over time: every method's reproduction, the push,
#    the tensions, the compensation terms and the EST error behind `Δl_h`.
#
# Inputs: `MJX_MUSC_RUN` (the run directory; default the newest complete run in
# `runs/comparison/`), `MJX_MUSC_FIGURES` (where the figures go; default
# `<run>.analysis/` next to the run). Every computation is a function of
# `mjx_musc.report.analysis`.

# %%
from mjx_musc import runtime
from mjx_musc.report import analysis, tables

runtime.configure()  # mjx-musc's process-wide settings (docs/design.md §6.5)

RUN_DIR = analysis.run_from_env("MJX_MUSC_RUN", "comparison")
TEACHING = 0  # the teaching inspected in section 3 (0 .. n_teachings − 1)
LIMITER = None  # the limiter setting drawn there: "off", "on" (None: the last the run taught)
FIGURES = analysis.figures_dir(RUN_DIR)
print(f"run: {RUN_DIR}\nfigures: {FIGURES}")

# %% [markdown]
# ## 1. The run

# %%
run = analysis.load_comparison(RUN_DIR)
exp = run.config.experiment
print(f"{run.n_teachings} teachings × limiter {run.limiter_labels} × {len(run.methods)} methods; "
      f"{exp.motion.duration:g} s motion ({run.time.size} keyframes), body model "
      f"{exp.body_model}, {run.metrics['backend']} ({run.metrics['device']})")
print()
print(tables.format_table(run.table))
for label, order in run.metrics["ranking"].items():
  print(f"limiter {label}: {order}")
if run.metrics["excluded_teachings"]:
  print("left out (NaN/inf):", run.metrics["excluded_teachings"])

# %% [markdown]
# Paired differences to ALL over the same teachings (`E_paired.csv`): a CI above 0 means
# ALL is more accurate than that method.

# %%
print(analysis.format_rows(run.paired, ["limiter", "method", "n", "mean_diff_deg",
                                        "ci95_low_deg", "ci95_high_deg",
                                        "reference_better_fraction"]))

# %%
for label, d in run.metrics["diagnostics"].items():
  print(f"limiter {label}: teaching moved the arm {d['teaching_deviation_mean_deg']:.2f}° "
        f"on average (max {d['teaching_deviation_max_deg']:.1f}°), Δl_e up to "
        f"{d['max_delta_l_e_mm']:.1f} mm, tensions up to {d['teaching_max_tension_n']:.0f} N; "
        f"original vs θ_ref {d['original_vs_theta_ref_deg']:.2f}°")

# %% [markdown]
# ## 2. The paper's figures
#
# `E` bars with 95 % CIs, `|θ_data − θ_rep|` over time (mean and 25–75 % band over the
# teachings, and the run's `plot_teaching`), and that teaching's joint angles.

# %%
paper = analysis.comparison_figures(run)
analysis.show(paper)
saved = analysis.save_figures(paper, FIGURES, prefix="comparison_")

# %% [markdown]
# ## 3. One teaching over time
#
# Change `TEACHING` (and `LIMITER`) in the first cell and rerun. The table ranks the
# methods on this teaching; the figures show every method's reproduction, the error
# series, the simulated human's push, the true tensions in teaching (with `f_max` when the
# limiter was on) and the compensation terms `Δl_e`, `Δl_h`, `Δl_s` with the EST error.

# %%
print(analysis.format_rows(analysis.teaching_summary(run, TEACHING),
                           ["limiter", "method", "E_deg", "rank", "max_push_n",
                            "teaching_deviation_deg"] + [f"E_{j}_deg" for j in run.joint_names]))

# %%
one = analysis.teaching_figures(run, TEACHING, LIMITER)
analysis.show(one)
saved += analysis.save_figures(one, FIGURES, prefix=f"teaching{TEACHING}_")
print("\n".join(str(p) for p in saved))

# %% [markdown]
# ## 4. The run's video
#
# The run renders one teaching (`experiment.video`; by default `plot_teaching`):
# original | teaching (the human's force as a red arrow at the hand) | ALL | THETA | NONE,
# with each panel's `‖θ_data − θ‖` in the caption. Where the run had no OpenGL backend
# this prints why.

# %%
analysis.show_video(*analysis.run_video(RUN_DIR))
