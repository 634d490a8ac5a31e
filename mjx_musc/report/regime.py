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
#: The paper's orderings on Musashi (§IV-B), most accurate first.
PAPER_ORDER = {"off": ("ALL", "W-H", "W-S", "NONE", "THETA"),
               "on": ("ALL", "W-HE", "W-ES", "W-E", "W-HS", "THETA", "W-S", "NONE")}
#: Each term's share: the method without the term (the others kept) against ALL.
TERM_WITHOUT = {"h": "W-ES", "s": "W-HE", "e": "W-HS"}
AXES = {"controller.stiffness": "K_n_per_m", "experiment.teaching.force_scale": "force_scale",
        "controller.limiter.f_max": "f_max_n", "realism.tendon_friction": "tendon_friction_n",
        "realism.joint_friction": "joint_friction_nm", "realism.sensor_bias": "sensor_bias_n",
        "realism.elastic_degradation": "elastic_degradation"}
#: The error-source arrays a sweep's E.npz holds (mjx_musc.report.tables.error_sources).
SOURCES = ("est_data_deg", "theta_ctrl_deg")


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
      for m in names:  # the five of the study, then whatever else the run compared
        row[f"E_{m}"] = float(E[:, names.index(m)].mean()) if keep.any() else float("nan")
      for key in SOURCES:  # what the errors are made of (absent in older runs)
        if key in a:
          row[key] = float(a[key][p, li, keep].mean()) if keep.any() else float("nan")
      if "ctrl_miss_deg" in a:
        row["ctrl_miss_deg"] = float(a["ctrl_miss_deg"][p, li])
      for term, without in TERM_WITHOUT.items():  # E without the term − E_ALL, paired
        if without in names:
          d, _, lo, hi = (stats.mean_ci(E[:, names.index(without)] - E[:, col["ALL"]])
                          if keep.any() else (float("nan"),) * 4)
          row.update({f"share_{term}": d, f"share_{term}_lo": lo, f"share_{term}_hi": hi})
      order = PAPER_ORDER["on" if on else "off"]
      row["paper_order"] = bool(all(m in names for m in order) and keep.any() and all(
          row[f"E_{a_}"] < row[f"E_{b_}"] for a_, b_ in zip(order, order[1:])))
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
  if runs.is_complete(sweep_dir) and (sweep_dir / "E.npz").is_file():  # one sweep run
    return [{"job": sweep_dir.name, **r} for r in regime_rows(sweep_dir, **kw)]
  jobs = [(j.path.name, j.path) for j in runs.sweep_jobs(sweep_dir) if j.complete]
  for sub in sorted(p for p in sweep_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
    if not runs.sweep_jobs(sub) or (sub / runs.CONFIG).is_file():
      continue  # a run (listed above) or no multirun below
    jobs += [(f"{sub.name}/{j.path.name}", j.path) for j in runs.sweep_jobs(sub) if j.complete]
  jobs = [(name, path) for name, path in jobs if _is_sweep(path)]  # not e.g. an ORACLE run
  if not jobs:
    raise ConfigError(f"{sweep_dir}: no completed mjx-musc job")
  rows = []
  for name, path in jobs:
    rows += [{"job": name, **r} for r in regime_rows(path, **kw)]
  return rows


def _is_sweep(run_dir: pathlib.Path) -> bool:
  """Whether a completed run is a sweep (``experiment.kind: sweep`` in its config): a
  comparison or task run kept beside the jobs is not a row of the regime table."""
  from omegaconf import OmegaConf

  try:
    kind = OmegaConf.select(OmegaConf.load(run_dir / runs.CONFIG), "experiment.kind")
  except Exception:  # noqa: BLE001 - unreadable (YAML, OmegaConf errors): regime_rows names it
    return True
  return kind in (None, "sweep")


def _ci(v: float, lo: float, hi: float, digits: int = 2) -> str:
  return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


#: Markdown heads and formats of the axis columns (those the rows have are shown).
_AXIS_COLUMNS = {"K_n_per_m": ("K N/mm", lambda v: f"{v / 1e3:g}"),
                 "force_scale": ("force ×", lambda v: f"{v:g}"),
                 "f_max_n": ("f_max N", lambda v: f"{v:g}"),
                 "tendon_friction_n": ("tendon fr. N", lambda v: f"{v:g}"),
                 "joint_friction_nm": ("joint fr. N·m", lambda v: f"{v:g}"),
                 "sensor_bias_n": ("bias N", lambda v: f"{v:g}"),
                 "elastic_degradation": ("degr.", lambda v: f"{v:g}")}


def format_regime(rows: Sequence[Mapping[str, Any]]) -> str:
  """The regime table as Markdown (one line per body model × point × limiter): the axes
  the rows have, ``D``, E of ALL / THETA / NONE, the paper's ratios and ``W-H − W-S`` with
  their 95 % intervals, and — where the runs saved them — what the errors are made of:
  EST on the teaching data, the original's CTRL miss, THETA's CTRL part, and each term's
  share (``E`` without it − ``E_ALL``)."""
  axes = [k for k in _AXIS_COLUMNS if any(k in r for r in rows)]
  sources = [k for k in ("est_data_deg", "ctrl_miss_deg", "theta_ctrl_deg")
             if any(k in r for r in rows)]
  shares = [t for t in TERM_WITHOUT if any(f"share_{t}" in r for r in rows)]
  head = (["body model"] + [_AXIS_COLUMNS[k][0] for k in axes]
          + ["limiter", "n", "D °", "E_ALL °", "E_THETA °", "E_NONE °", "ALL/THETA",
             "ALL/NONE", "W-H − W-S °"]
          + [{"est_data_deg": "EST on data °", "ctrl_miss_deg": "CTRL miss °",
              "theta_ctrl_deg": "THETA's CTRL °"}[k] for k in sources]
          + [f"share Δl_{t} °" for t in shares] + ["paper?"])
  lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
  nan = float("nan")
  for r in rows:
    paper = [w for w, flag in (("ratio", r["paper_ratio"]), ("W-H>W-S", r["paper_wh_ws"]),
                               ("order", r.get("paper_order", False))) if flag]
    lines.append("| " + " | ".join(
        [str(r["body_model"])] + [_AXIS_COLUMNS[k][1](r.get(k, nan)) for k in axes]
        + [r["limiter"], str(r["n"]), f"{r['deviation_deg']:.2f}", f"{r['E_ALL']:.3f}",
           f"{r['E_THETA']:.3f}", f"{r['E_NONE']:.3f}",
           _ci(r["all_theta"], r["all_theta_lo"], r["all_theta_hi"]),
           _ci(r["all_none"], r["all_none_lo"], r["all_none_hi"]),
           _ci(r["wh_minus_ws"], r["wh_minus_ws_lo"], r["wh_minus_ws_hi"], 3)]
        + [f"{r.get(k, nan):.3f}" for k in sources]
        + [_ci(r.get(f"share_{t}", nan), r.get(f"share_{t}_lo", nan),
               r.get(f"share_{t}_hi", nan), 3) for t in shares]
        + [" + ".join(paper) or "—"]) + " |")
  return "\n".join(lines) + "\n"


def regime_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
  """``E_ALL/E_THETA``, ``E_ALL/E_NONE`` and ``E_W-H − E_W-S`` against the mean teaching
  deviation ``D``: columns the three quantities, rows limiter off and on; one line per
  body model × ``K`` (points ordered by force scale), 95 % intervals as error bars, the
  paper's values dotted; ratios on a log scale."""
  fig = Figure(figsize=(13, 7), layout="constrained")
  axes = fig.subplots(2, 3, sharex=True, squeeze=False)
  fig.suptitle("Regime study: the paper's ratios against the teaching magnitude D")
  # One line per body model × the axes other than the one that grows D along it (the
  # force scale, or the tendon friction of the realism regime).
  along = ("force_scale", "tendon_friction_n")
  fixed = [k for k in _AXIS_COLUMNS if k not in along and any(k in r for r in rows)]
  key_of = lambda r: (r["body_model"],) + tuple(r.get(k, 0.0) for k in fixed)  # noqa: E731
  series = sorted({key_of(r) for r in rows}, key=lambda s: (s[0],) + tuple(-v for v in s[1:]))
  colors = [colormaps["tab10"](i % 10) for i in range(len(series))]
  quantities = [("all_theta", "E_ALL / E_THETA"), ("all_none", "E_ALL / E_NONE"),
                ("wh_minus_ws", "E_W-H − E_W-S (°)")]
  for li, label in enumerate(("off", "on")):
    for qi, (key, title) in enumerate(quantities):
      ax = axes[li, qi]
      for ser, color in zip(series, colors):
        pts = sorted((r for r in rows if r["limiter"] == label and key_of(r) == ser),
                     key=lambda r: r["deviation_deg"])
        if not pts:
          continue
        k = pts[0].get("K_n_per_m", 5e4)
        name = ", ".join([str(ser[0])] + [f"{_AXIS_COLUMNS[f][0]} {_AXIS_COLUMNS[f][1](v)}"
                                          for f, v in zip(fixed, ser[1:])])
        x = np.array([r["deviation_deg"] for r in pts])
        y = np.array([r[key] for r in pts])
        err = np.abs(np.array([[r[f"{key}_lo"] for r in pts], [r[f"{key}_hi"] for r in pts]])
                     - y)
        ax.errorbar(x, y, yerr=err, marker="o" if k >= 5e4 else "s", ms=4, capsize=2,
                    color=color, ls="-" if k >= 5e4 else "--", label=name)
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
  parser.add_argument("sweep_dir", help="hydra.sweep.dir of mjx-musc -m experiment=regime, "
                      "a directory holding such multiruns, or one sweep run")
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
