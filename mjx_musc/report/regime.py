"""The regime study: in which regime, if any, the paper's ratios appear (docs/results.md).

``mjx-musc -m experiment=regime body_model=mae_pushes,mae_no_pushes,exact`` runs one sweep
per body model over the stiffness control ``K`` × the teaching's force scale, limiter off
and on. This module joins those jobs into one table, one row per body model × point ×
limiter setting:

* ``deviation_deg``: the mean teaching magnitude ``D = mean_t ‖θ_data − θ_orig‖₂``
  (:func:`mjx_musc.report.tables.deviation_deg`) over the point's kept teachings;
* ``E_<method>``: the mean ``E`` of ALL, W-H, W-S, NONE, THETA;
* ``all_theta``, ``all_none`` with ``_lo``/``_hi``: ``E_ALL / E_THETA`` and
  ``E_ALL / E_NONE`` with paired bootstrap 95 % intervals
  (:func:`mjx_musc.report.stats.paired_ratio_ci`);
* ``wh_minus_ws`` with ``_lo``/``_hi``: the paired difference ``E_W-H − E_W-S`` (deg,
  Student t; negative: W-H more accurate, the paper's ``W-H > W-S``);
* ``paper_ratio``: whether the point shows the paper's ``E_ALL/E_THETA`` — about one half
  without the limiter (the interval reaches 0.5 or lies below it) and below one third
  with it (the interval's upper end below 1/3); ``paper_wh_ws``: the interval of
  ``E_W-H − E_W-S`` below 0. Both are false at force scale 0: without a push the
  teaching equals the original and there is no taught change to reproduce.

``mjx-musc-regime SWEEP_DIR`` writes ``regime.csv``, ``regime.md`` and ``regime.png``
(the three quantities against ``D``) into the multirun's directory.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from mjx_musc import runs
from mjx_musc.report import plotting, stats
from mjx_musc.errors import ConfigError

PAPER_ALL_THETA = {"off": 0.5, "on": 1.0 / 3.0}  # the paper's E_ALL / E_THETA (§IV-B)
METHODS = ("ALL", "W-H", "W-S", "NONE", "THETA")
AXES = {"controller.stiffness": "K_n_per_m", "experiment.teaching.force_scale": "force_scale"}


def regime_rows(run_dir: str | pathlib.Path, *, n_resamples: int = 2000, seed: int = 0
                ) -> list[dict[str, Any]]:
  """The regime table of one completed sweep run (one body model).

  Args:
    run_dir: a sweep run directory with ``E.npz`` (``E (P, L, N, M)``, ``valid``,
      ``deviation_deg (P, L, N)``, ``point_values``, ``axis_names``, ``methods``,
      ``limiter``) and ``metrics.json`` (``body_model``).
    n_resamples, seed: of the paired bootstrap ratios.

  Returns:
    One row per point × limiter setting (columns in the module docstring).

  Raises:
    ConfigError: naming the file that is missing or lacks a method or array.
  """
  run_dir = pathlib.Path(run_dir)
  npz, mjson = run_dir / "E.npz", run_dir / "metrics.json"
  for f in (npz, mjson):
    if not f.is_file():
      raise ConfigError(f"{f}: missing (not a completed sweep run)")
  a = runs.load_npz(npz)
  if "deviation_deg" not in a:
    raise ConfigError(f"{npz}: no deviation_deg (a sweep run older than the regime study)")
  metrics = json.loads(mjson.read_text())
  names = [str(m) for m in a["methods"]]
  missing = [m for m in METHODS if m not in names]
  if missing:
    raise ConfigError(f"{run_dir}: experiment.methods lacks {missing}")
  col = {m: names.index(m) for m in METHODS}
  axis_names = [str(k) for k in a["axis_names"]]
  body_model = str(metrics.get("body_model", "?"))
  rows = []
  for p, values in enumerate(a["point_values"]):
    for li, on in enumerate(a["limiter"]):
      keep = a["valid"][p, li]
      E = a["E"][p, li, keep]  # (n, M)
      row: dict[str, Any] = {"body_model": body_model}
      row.update({AXES.get(k, k): float(v) for k, v in zip(axis_names, values)})
      row.update({"limiter": "on" if on else "off", "n": int(keep.sum()),
                  "deviation_deg": float(a["deviation_deg"][p, li, keep].mean())
                  if keep.any() else float("nan")})
      for m in METHODS:
        row[f"E_{m}"] = float(E[:, col[m]].mean()) if keep.any() else float("nan")
      for key, ref in (("all_theta", "THETA"), ("all_none", "NONE")):
        den = row[f"E_{ref}"]
        row[key] = row["E_ALL"] / den if den > 0 else float("nan")
        row[f"{key}_lo"], row[f"{key}_hi"] = stats.paired_ratio_ci(
            E[:, col["ALL"]], E[:, col[ref]], n_resamples=n_resamples, seed=seed)
      d, _, lo, hi = (stats.mean_ci(E[:, col["W-H"]] - E[:, col["W-S"]]) if keep.any()
                      else (float("nan"),) * 4)
      row.update(wh_minus_ws=d, wh_minus_ws_lo=lo, wh_minus_ws_hi=hi)
      target = PAPER_ALL_THETA[row["limiter"]]
      taught = row.get("force_scale", 1.0) > 0  # without a push there is nothing to reproduce
      row["paper_ratio"] = taught and bool(row["all_theta_lo"] <= target if row["limiter"] == "off"
                                           else row["all_theta_hi"] < target)
      row["paper_wh_ws"] = taught and bool(hi < 0)
      rows.append(row)
  return rows


def collect_regime(sweep_dir: str | pathlib.Path, **kw: Any) -> list[dict[str, Any]]:
  """:func:`regime_rows` of every completed job of a multirun, in job order.

  Raises:
    ConfigError: if ``sweep_dir`` holds no completed job.
  """
  sweep_dir = pathlib.Path(sweep_dir)
  if not sweep_dir.is_dir():
    raise ConfigError(f"{sweep_dir}: not a directory")
  jobs = [j for j in runs.sweep_jobs(sweep_dir) if j.complete]
  if not jobs:
    raise ConfigError(f"{sweep_dir}: no completed mjx-musc job")
  rows = []
  for job in jobs:
    rows += [{"job": job.path.name, **r} for r in regime_rows(job.path, **kw)]
  return rows


def _ci(v: float, lo: float, hi: float, digits: int = 2) -> str:
  return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def format_regime(rows: Sequence[Mapping[str, Any]]) -> str:
  """The regime table as Markdown (one line per body model × point × limiter)."""
  head = ["body model", "K N/mm", "force ×", "limiter", "n", "D °", "E_ALL °", "E_THETA °",
          "E_NONE °", "ALL/THETA", "ALL/NONE", "W-H − W-S °", "paper?"]
  lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
  for r in rows:
    paper = ("ratio" if r["paper_ratio"] else "") + (
        (" + " if r["paper_ratio"] else "") + "W-H>W-S" if r["paper_wh_ws"] else "")
    lines.append("| " + " | ".join([
        str(r["body_model"]), f"{r.get('K_n_per_m', float('nan')) / 1e3:g}",
        f"{r.get('force_scale', float('nan')):g}", r["limiter"], str(r["n"]),
        f"{r['deviation_deg']:.2f}", f"{r['E_ALL']:.3f}", f"{r['E_THETA']:.3f}",
        f"{r['E_NONE']:.3f}", _ci(r["all_theta"], r["all_theta_lo"], r["all_theta_hi"]),
        _ci(r["all_none"], r["all_none_lo"], r["all_none_hi"]),
        _ci(r["wh_minus_ws"], r["wh_minus_ws_lo"], r["wh_minus_ws_hi"], 3),
        paper or "—"]) + " |")
  return "\n".join(lines) + "\n"


def regime_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
  """``E_ALL/E_THETA``, ``E_ALL/E_NONE`` and ``E_W-H − E_W-S`` against the mean teaching
  deviation ``D``: columns the three quantities, rows limiter off and on; one line per
  body model × ``K`` (points ordered by force scale), 95 % intervals as error bars, the
  paper's values dotted; ratios on a log scale."""
  fig = Figure(figsize=(13, 7), layout="constrained")
  axes = fig.subplots(2, 3, sharex=True, squeeze=False)
  fig.suptitle("Regime study: the paper's ratios against the teaching magnitude D")
  series = sorted({(r["body_model"], r.get("K_n_per_m", 0.0)) for r in rows},
                  key=lambda s: (s[0], -s[1]))
  colors = [colormaps["tab10"](i % 10) for i in range(len(series))]
  quantities = [("all_theta", "E_ALL / E_THETA"), ("all_none", "E_ALL / E_NONE"),
                ("wh_minus_ws", "E_W-H − E_W-S (°)")]
  for li, label in enumerate(("off", "on")):
    for qi, (key, title) in enumerate(quantities):
      ax = axes[li, qi]
      for (bm, k), color in zip(series, colors):
        pts = sorted((r for r in rows if r["limiter"] == label and r["body_model"] == bm
                      and r.get("K_n_per_m", 0.0) == k), key=lambda r: r["deviation_deg"])
        if not pts:
          continue
        x = np.array([r["deviation_deg"] for r in pts])
        y = np.array([r[key] for r in pts])
        err = np.abs(np.array([[r[f"{key}_lo"] for r in pts], [r[f"{key}_hi"] for r in pts]])
                     - y)
        ax.errorbar(x, y, yerr=err, marker="o" if k >= 5e4 else "s", ms=4, capsize=2,
                    color=color, ls="-" if k >= 5e4 else "--",
                    label=f"{bm}, K = {k / 1e3:g} N/mm")
      ref = {"all_theta": PAPER_ALL_THETA[label], "all_none": None, "wh_minus_ws": 0.0}[key]
      if ref is not None:
        ax.axhline(ref, color="k", ls=":", lw=1,
                   label="paper" if key == "all_theta" else None)
      if key != "wh_minus_ws":  # log: at D ≈ 0 NONE's E is the noise floor, ratios reach ~50
        ax.axhline(1.0, color="0.6", lw=0.8)
        ax.set_yscale("log")
      ax.set_title(f"{title}, limiter {label}")
      if li == 1:
        ax.set_xlabel("mean teaching deviation D (°)")
  axes[0, 0].legend(fontsize=7)
  return fig


def main(argv: Sequence[str] | None = None) -> int:
  """``mjx-musc-regime SWEEP_DIR``: the regime table and figure of a regime multirun."""
  parser = argparse.ArgumentParser(prog="mjx-musc-regime", description=main.__doc__)
  parser.add_argument("sweep_dir", help="hydra.sweep.dir of mjx-musc -m experiment=regime")
  parser.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
  parser.add_argument("--seed", type=int, default=0, help="bootstrap seed")
  args = parser.parse_args(argv)
  try:
    rows = collect_regime(args.sweep_dir, n_resamples=args.resamples, seed=args.seed)
  except ConfigError as e:
    print(f"mjx-musc-regime: {e}", file=sys.stderr)
    return 2
  out = pathlib.Path(args.sweep_dir)
  runs.write_csv(out / "regime.csv", rows)
  runs.atomic_write_text(out / "regime.md", format_regime(rows))
  plotting.save_figure(regime_figure(rows), out / "regime.png")
  print(format_regime(rows))
  print(f"{len(rows)} rows -> {out / 'regime.csv'}, regime.md, regime.png")
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
