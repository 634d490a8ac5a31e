"""Tables and figures of the task experiments (wiping §IV-C, drawing §IV-D): per method the
task metrics over variations (mean, 95 % CI, ratios to NONE and THETA with paired bootstrap
CIs), paired differences, and the wiping/drawing figures of one variation.

The metrics themselves are computed by :func:`mjx_musc.protocol.tasks.task_metrics`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mjx_musc.frames import to_world
from mjx_musc.protocol.tasks import (ROLES, TaskExperiment, TaskResult, TaskSetup, Variations,
                                     board_coordinates, window_keyframes)
from mjx_musc.report import plotting
from mjx_musc.report.stats import mean_ci, paired_ratio_ci
from mjx_musc.report.tables import ratio_cell


#: Metrics whose ratio to NONE's / THETA's is a comparison of sizes (task_table's ratios;
#: a fitted circle's radius is not: its target is the guide's).
RATIO_METRICS = ("contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg",
                 "trace_distance_mm", "circularity_error")


#: The references of the ratios.
RATIO_REFERENCES = ("NONE", "THETA")


def task_table(metrics: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
               *, n_resamples: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
  """Long table: one row per (row name, metric).

  Args:
    metrics: ``{metric: (V, R)}`` (:func:`task_metrics`).
    names: the ``R`` row names.
    valid: ``(V,)`` variations kept.
    n_resamples, seed: of the ratios' paired bootstrap
      (:func:`mjx_musc.report.stats.paired_ratio_ci`).

  Returns:
    Rows ``row, metric, n`` (defined values over the valid variations), ``n_valid``,
    ``mean, std, ci95_low, ci95_high`` (Student t), ``median`` and, for each reference
    of :data:`RATIO_REFERENCES` among the rows, ``ratio_to_<REF>, ratio_<ref>_lo,
    ratio_<ref>_hi``: the ratio of the means over the variations where both rows are
    defined and its paired bootstrap 95 % interval (NaN for metrics not in
    :data:`RATIO_METRICS`).
  """
  refs = [r for r in RATIO_REFERENCES if r in names]
  nan = float("nan")
  rows = []
  for j, name in enumerate(names):
    for key, x in metrics.items():
      vals = x[valid, j]
      vals = vals[np.isfinite(vals)]
      if not vals.size:
        if key == "E_deg" and name in ROLES:
          continue
        m = sd = lo = hi = med = nan
      else:
        m, sd, lo, hi = mean_ci(vals)
        med = float(np.median(vals))
      row = {"row": name, "metric": key, "n": int(vals.size), "n_valid": int(valid.sum()),
             "mean": m, "std": sd, "ci95_low": lo, "ci95_high": hi, "median": med}
      for ref in refs:
        k = list(names).index(ref)
        both = valid & np.isfinite(x[:, j]) & np.isfinite(x[:, k])  # paired variations
        a, b = x[both, j], x[both, k]
        ratio = rlo = rhi = nan
        if key in RATIO_METRICS and a.size and b.mean() > 0:
          ratio = float(a.mean() / b.mean())
          rlo, rhi = paired_ratio_ci(a, b, n_resamples=n_resamples, seed=seed)
        row |= {f"ratio_to_{ref}": ratio, f"ratio_{ref.lower()}_lo": rlo,
                f"ratio_{ref.lower()}_hi": rhi}
      rows.append(row)
  return rows


def paired_table(metrics: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
                 *, reference: str = "ALL") -> list[dict[str, Any]]:
  """Paired differences ``row − reference`` per metric over the variations where both
  are defined (the same scene, teacher and noise)."""
  if reference not in names:
    return []
  ref = list(names).index(reference)
  rows = []
  for j, name in enumerate(names):
    if j == ref:
      continue
    for key, x in metrics.items():
      d = x[valid, j] - x[valid, ref]
      d = d[np.isfinite(d)]
      if not d.size:
        continue
      m, _, lo, hi = mean_ci(d)
      rows.append({"row": name, "reference": reference, "metric": key, "n": int(d.size),
                   "mean_diff": m, "ci95_low": lo, "ci95_high": hi})
  return rows


def format_task_table(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], *,
                      markdown: bool = False, stat: str = "mean") -> str:
  """Rows × metrics as terminal text or Markdown: ``stat`` ``"mean"`` gives
  ``mean [95 % CI]``, ``"median"`` the median, ``"NONE"`` / ``"THETA"`` the ratio to that
  row with its paired bootstrap CI (``0.70 [0.62, 0.80]``)."""
  by = {(r["row"], r["metric"]): r for r in rows}
  names = list(dict.fromkeys(r["row"] for r in rows))

  def cell(name: str, key: str) -> str:
    r = by.get((name, key))
    if r is None or not np.isfinite(r["mean"]):
      return "—" if r is None else f"n/a (n={r['n']})"
    short = f" (n={r['n']})" if r["n"] < r["n_valid"] else ""
    if stat == "median":
      return f"{r['median']:.3g}{short}"
    if stat in RATIO_REFERENCES:
      return ratio_cell(r, stat) if np.isfinite(r.get(f"ratio_to_{stat}", np.nan)) else "—"
    ci = (f" [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]" if np.isfinite(r["ci95_low"])
          else "")
    return f"{r['mean']:.3g}{ci}{short}"

  head = ["row"] + list(metrics)
  body = [[n] + [cell(n, k) for k in metrics] for n in names]
  if markdown:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in body]) + "\n"
  widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
  fmt = lambda c: "  ".join(x.ljust(w) for x, w in zip(c, widths))
  return "\n".join([fmt(head)] + [fmt(c) for c in body]) + "\n"


def task_table_markdown(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> str:
  """``task_table.md``: mean [95 % CI], median, and the ratios to NONE and THETA (paired
  over variations, bootstrap 95 % CI) of the metrics where a ratio makes sense."""
  names = {r["row"] for r in rows}
  ratios = [k for k in metrics if k in RATIO_METRICS]
  parts = [("mean [95 % CI] over variations", "mean", list(metrics)),
           ("median over variations", "median", list(metrics))]
  parts += [(f"ratio to {ref}'s mean (paired variations) [95 % bootstrap CI]", ref, ratios)
            for ref in RATIO_REFERENCES if ref in names]
  return "\n".join(f"{title}:\n\n{format_task_table(rows, keys, markdown=True, stat=stat)}"
                   for title, stat, keys in parts)


def _times(setup: TaskSetup) -> np.ndarray:
  return setup.spec.keyframe_period * (1 + np.arange(setup.spec.n_keyframes))


def _shown(names: Sequence[str]) -> list[str]:
  return [n for n in ("ALL", "ALL-mask", "NONE", "THETA") if n in names]


def wiping_figure(exp: TaskExperiment, setup: TaskSetup, var: Variations, res: TaskResult,
                  i: int) -> Figure:
  """Side view of the hand paths of variation ``i`` over the box, and the normal force."""
  fig = Figure(figsize=(11, 4.4), layout="constrained")
  ax, axf = fig.subplots(1, 2, width_ratios=[1, 1.3])
  g = setup.body.mj_model.geom_size[setup.body.spec.contact_geom_ids[setup.contact_geom]]
  c = var.object_pos[i]
  ax.add_patch(Rectangle((c[0] - g[0], c[2] - g[2]), 2 * g[0], 2 * g[2], color="0.85",
                         label="box (this variation)"))
  tool = res.site_pos[i, :, :, setup.tool_site]
  ax.plot(setup.plan[:, 0], setup.plan[:, 2], "k:", lw=1, label="IK plan (nominal box)")
  rows = ["original", "teaching"] + _shown(res.names)
  colors = plotting._colors(len(rows))
  for k, name in enumerate(rows):
    j = res.names.index(name)
    ax.plot(tool[j, :, 0], tool[j, :, 2], color="k" if name == "teaching" else colors[k],
            lw=2.0 if name == "teaching" else 1.2, label=name)
    axf.plot(_times(setup), res.contact_force[i, j, :, setup.contact_geom],
             color="k" if name == "teaching" else colors[k],
             lw=2.0 if name == "teaching" else 1.2, label=name)
  ax.set_aspect("equal")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("z (m)")
  ax.set_title(f"hand centre, variation {i}", fontsize="medium")
  ax.legend(fontsize="x-small")
  axf.axvspan(*exp.window, color="0.9", lw=0, label="vertical stroke")
  axf.set_xlabel("time (s)")
  axf.set_ylabel("normal force on the box (N)")
  axf.grid(alpha=0.3)
  axf.legend(fontsize="x-small", ncol=2)
  fig.suptitle("box wiping: original, teaching and reproductions")
  return fig


def drawing_figure(exp: TaskExperiment, setup: TaskSetup, var: Variations, res: TaskResult,
                   i: int) -> Figure:
  """The paper's drawing result: the pen-tip traces on the board while in contact —
  original (square), teaching (circle), reproductions — for variation ``i``."""
  rows = ["original", "teaching"] + _shown(res.names)
  fig = Figure(figsize=(3.0 * len(rows), 3.4), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(rows), sharex=True, sharey=True))
  win = window_keyframes(setup.spec.n_keyframes, setup.spec.keyframe_period, exp.window)
  uv = lambda p: 1e3 * board_coordinates(p, var.object_pos[i], var.object_yaw[i],
                                         exp.guide.axes)
  plan = uv(to_world(setup.path_local, var.object_pos[i], var.object_yaw[i]))[win]
  circle = uv(res.guide[i])[win]
  for ax, name in zip(axes, rows):
    j = res.names.index(name)
    p = uv(res.site_pos[i, j, :, setup.tool_site])[win]
    touch = res.contact_force[i, j, win, setup.contact_geom] > exp.contact_threshold
    ax.plot(plan[:, 0], plan[:, 1], ":", color="0.6", lw=1)
    ax.plot(circle[:, 0], circle[:, 1], "--", color="0.6", lw=1)
    ax.plot(p[:, 0], p[:, 1], color="0.8", lw=0.8)
    ax.plot(np.where(touch, p[:, 0], np.nan), np.where(touch, p[:, 1], np.nan), "C0", lw=2)
    ax.set_title(f"{name} ({100 * touch.mean():.0f} % contact)", fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("board y (mm)")
  axes[0].set_ylabel("board z (mm)")
  fig.suptitle(f"drawing, variation {i}: pen tip in contact (blue), off the board (grey); "
               "planned square dotted, guided circle dashed", fontsize="medium")
  return fig


def bars_figure(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], title: str
                ) -> Figure:
  """Mean of each metric per row with 95 % CIs."""
  fig = Figure(figsize=(3.6 * len(metrics), 3.6), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(metrics)))
  names = list(dict.fromkeys(r["row"] for r in rows))
  colors = plotting._colors(len(names))
  for ax, key in zip(axes, metrics):
    block = {r["row"]: r for r in rows if r["metric"] == key}
    shown = [n for n in names if n in block]
    mean = np.array([block[n]["mean"] for n in shown])
    err = np.array([[m - block[n]["ci95_low"], block[n]["ci95_high"] - m]
                    for n, m in zip(shown, mean)]).T
    ax.bar(np.arange(len(shown)), mean, yerr=np.nan_to_num(err), capsize=3,
           color=[colors[names.index(n)] for n in shown])
    ax.set_xticks(np.arange(len(shown)), shown, rotation=60, ha="right", fontsize="small")
    ax.set_title(key, fontsize="medium")
    ax.grid(alpha=0.3, axis="y")
  fig.suptitle(title)
  return fig
