"""Analysis of saved runs, for the notebooks in ``notebooks/`` (and any script).

Everything a notebook computes lives here, typed, documented and tested; the notebooks
only choose inputs and show what these functions return. Two groups here:

* **Loading** — :func:`load_comparison` and :func:`load_sweep` read a complete run
  directory of ``mjx-musc`` (``experiment=comparison`` / ``experiment=sweep``) into a
  frozen dataclass of its config, metrics, tables (:func:`read_table`: CSV with numbers as
  numbers) and arrays (:func:`mjx_musc.runs.load_npz`); :func:`latest_run` finds the newest
  complete run, :func:`run_from_env` the one an environment variable names.
* **Figures of a run** — the paper's comparison figures redrawn from the saved arrays with
  :mod:`mjx_musc.report.figures` (the functions the comparison run uses) (:func:`comparison_figures`), one
  teaching in detail (:func:`teaching_figures`, :func:`compensation_terms_figure`), and a
  sweep's ``E`` against its axes (:func:`sweep_axis_figures`, through
  :func:`mjx_musc.report.figures.e_against_axis_figure`), over two axes (:func:`e_heatmap_figure`)
  and against the number of teachings (:func:`e_vs_teachings_figure`).
* **The MAE over the workspace** — in :mod:`mjx_musc.report.mae_analysis`.

Figures are :class:`matplotlib.figure.Figure` objects (no pyplot); :func:`show` displays
them in Jupyter, :func:`save_figures` writes them (PNG) with
:func:`mjx_musc.report.plotting.save_figure`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import pathlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from omegaconf import DictConfig, OmegaConf

from mjx_musc import runs
from mjx_musc.report import figures, plotting, ranking, tables
from mjx_musc.schema import get_value
from mjx_musc.errors import ConfigError

LIMITER_NAMES = {"off": False, "on": True}


def load_run_config(run_dir: str | os.PathLike) -> DictConfig:
  """A run's ``config.yaml`` as a read-only OmegaConf node (attribute access:
  ``cfg.experiment.n_teachings``).

  The run directory is the interface between runners and reports: the file holds every
  field resolved (the runner wrote it after validation), so reading it needs no runner's
  schema. :func:`mjx_musc.runners.registry.load_run_config` gives the validated dataclass.
  """
  path = pathlib.Path(run_dir) / "config.yaml"
  if not path.is_file():
    raise ConfigError(f"{path}: not found")
  cfg = OmegaConf.load(path)
  OmegaConf.set_readonly(cfg, True)
  return cfg


# -------------------------------------------------------------------------- finding runs


def _search_roots(root: str | os.PathLike | None) -> list[pathlib.Path]:
  if root is not None:
    return [pathlib.Path(root).expanduser()]
  cwd = pathlib.Path.cwd()
  return [cwd / "runs", cwd.parent / "runs"]  # the checkout's runs/, also from notebooks/


def latest_run(experiment: str, root: str | os.PathLike | None = None, *,
               require: Sequence[str] = ()) -> pathlib.Path:
  """The newest complete run directory ``<root>/<experiment>/<timestamp>``.

  Args:
    experiment: the experiment name (``comparison``, ``sweep``, ...: ``experiment.name``).
    root: ``run.root`` of the runs; default ``./runs``, else ``../runs`` (from
      ``notebooks/``).
    require: file or directory names the run must hold (e.g. ``["checkpoint"]``).

  Raises:
    FileNotFoundError: if there is none, saying how to make one.
  """
  for base in _search_roots(root):
    found = [p for p in runs.iter_runs(base, experiment)
             if all((p / name).exists() for name in require)]
    if found:
      return max(found, key=lambda p: (p / runs.COMPLETE).stat().st_mtime)
  where = " or ".join(str(b / experiment) for b in _search_roots(root))
  raise FileNotFoundError(
      f"no complete {experiment} run in {where}"
      + (f" holding {list(require)}" if require else "")
      + f"; make one with `mjx-musc experiment={experiment}` (or small ones with "
      "`python notebooks/make_small_results.py runs/small`) and point the notebook at it "
      "with its environment variable")


def run_from_env(variable: str, experiment: str, *, require: Sequence[str] = ()
                 ) -> pathlib.Path:
  """The run directory named by the environment ``variable``, else :func:`latest_run`."""
  value = os.environ.get(variable)
  if value:
    path = pathlib.Path(value).expanduser()
    if not path.exists():
      raise FileNotFoundError(f"{variable}={value}: no such directory")
    return path
  return latest_run(experiment, require=require)


def figures_dir(run_dir: str | os.PathLike, variable: str = "MJX_MUSC_FIGURES", *,
                create: bool = True) -> pathlib.Path:
  """Where a notebook saves its figures: ``$variable`` if set, else ``<run>.analysis``.

  The default sits next to the run directory, not inside it: a complete run directory is
  never written into again (:mod:`mjx_musc.runs`).
  """
  run_dir = pathlib.Path(run_dir).expanduser().resolve()
  value = os.environ.get(variable)
  path = pathlib.Path(value).expanduser() if value else run_dir.with_name(run_dir.name
                                                                          + ".analysis")
  if create:
    path.mkdir(parents=True, exist_ok=True)
  return path


# ------------------------------------------------------------------------------ tables


def _cell(text: str) -> Any:
  """A CSV cell as a Python value: ``""`` → NaN, ``True``/``False`` → bool, numbers →
  ``int`` (no fraction or exponent) or ``float``, anything else the string."""
  if text == "":
    return float("nan")
  if text in ("True", "False"):
    return text == "True"
  try:
    return int(text)
  except ValueError:
    pass
  try:
    return float(text)
  except ValueError:
    return text


def read_table(path: str | os.PathLike) -> list[dict[str, Any]]:
  """The rows of a CSV written by :func:`mjx_musc.runs.write_csv`, with numbers as numbers.

  Empty cells (NaN/inf when written) become NaN, so the rows of ``E_table.csv`` or
  ``sweep.csv`` can go straight into the figure functions of :mod:`mjx_musc.report.figures`.
  """
  with open(path, newline="", encoding="utf-8") as f:
    return [{k: _cell(v) for k, v in row.items()} for row in csv.DictReader(f)]


def select(rows: Iterable[Mapping[str, Any]], **where: Any) -> list[dict[str, Any]]:
  """The rows whose columns equal every ``where`` value (e.g. ``teaching=0``)."""
  return [dict(r) for r in rows if all(r.get(k) == v for k, v in where.items())]


def format_rows(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
                digits: int = 3) -> str:
  """Rows as an aligned text table (floats with ``digits`` decimals)."""
  if not rows:
    return "(no rows)\n"
  columns = list(columns or rows[0])
  fmt = lambda v: f"{v:.{digits}f}" if isinstance(v, float) else str(v)
  cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
  widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
  line = lambda vals: "  ".join(v.rjust(w) for v, w in zip(vals, widths))
  return "\n".join([line(columns)] + [line(row) for row in cells]) + "\n"


def _require(path: pathlib.Path, files: Sequence[str], what: str) -> None:
  if not path.is_dir():
    raise FileNotFoundError(f"{path}: not a directory")
  if not runs.is_complete(path):
    state = "FAILED" if (path / runs.FAILED).is_file() else "unfinished"
    raise ConfigError(f"{path}: not a complete run ({state}; no {runs.COMPLETE} marker)")
  missing = [f for f in files if not (path / f).is_file()]
  if missing:
    raise ConfigError(f"{path}: not a {what} run directory (missing {missing})")


# ------------------------------------------------------------------ comparison: loading


@dataclasses.dataclass(frozen=True)
class ComparisonRun:
  """A complete comparison run directory, loaded (:func:`load_comparison`).

  Axes of the arrays: ``L`` limiter settings, ``N`` teachings, ``M`` methods, ``T``
  keyframes, ``J`` joints, ``n`` muscles.

  Attributes:
    path: the run directory.
    config: its ``config.yaml`` (:func:`load_run_config`).
    metrics: ``metrics.json``.
    table: ``E_table.csv`` rows (limiter × method: ``n``, ``mean_deg``, CIs, median,
      rank, ratios to NONE / THETA with their bootstrap CIs, ...).
    paired: ``E_paired.csv`` rows (each method minus ALL), empty without ALL.
    per_teaching: ``E_per_teaching.csv`` rows (limiter × teaching × method: ``E_deg``,
      the teaching's magnitude ``deviation_deg``, ...).
    teaching: ``teaching.npz``: ``theta_ref (T, J)``, ``l_ref``/``f_ref (T, n)``,
      ``original_theta (L, T, J)``, ``teaching_<signal> (L, N, T, ...)`` (``theta``,
      ``l``, ``f``, ``tension``, ``delta_l_e``, ``external_force``), ``delta_l_h``,
      ``delta_l_s (L, N, T, n)``, ``theta_est (L, N, T, J)``; angles in rad, lengths m.
    reproduction: ``reproduction.npz``: ``theta_rep (L, N, M, T, J)``, ``E (L, N, M)``,
      ``E_per_joint (L, N, M, J)``, ``E_series (L, N, M, T)`` (deg), ``valid (L, N)``.
  """

  path: pathlib.Path
  config: Any
  metrics: dict[str, Any]
  table: list[dict[str, Any]]
  paired: list[dict[str, Any]]
  per_teaching: list[dict[str, Any]]
  teaching: dict[str, np.ndarray]
  reproduction: dict[str, np.ndarray]

  @property
  def methods(self) -> list[str]:
    return [str(m) for m in self.reproduction["methods"]]

  @property
  def limiter(self) -> list[bool]:
    return [bool(x) for x in self.reproduction["limiter_enabled"]]

  @property
  def limiter_labels(self) -> list[str]:
    return [tables.LIMITER_LABELS[on] for on in self.limiter]

  @property
  def joint_names(self) -> list[str]:
    return [str(j) for j in self.teaching["joint_names"]]

  @property
  def muscle_names(self) -> list[str]:
    return [str(m) for m in self.teaching["muscle_names"]]

  @property
  def n_teachings(self) -> int:
    return int(self.reproduction["E"].shape[1])

  @property
  def valid(self) -> np.ndarray:
    """``(L, N)`` teachings in the statistics (finite in every method)."""
    return np.asarray(self.reproduction["valid"], bool)

  @property
  def keyframe_period(self) -> float:
    return float(self.config.controller.keyframe_period)

  @property
  def time(self) -> np.ndarray:
    """``(T,)`` keyframe times, s (the end of each keyframe, as the run's figures)."""
    return self.keyframe_period * (1 + np.arange(self.teaching["theta_ref"].shape[0]))


COMPARISON_FILES = ("config.yaml", "metrics.json", "E_table.csv", "E_per_teaching.csv",
                    "teaching.npz", "reproduction.npz")


def load_comparison(run_dir: str | os.PathLike) -> ComparisonRun:
  """Load a complete ``mjx-musc`` comparison run directory.

  Raises:
    FileNotFoundError: no such directory.
    ConfigError: not complete (no ``COMPLETE``), or not a comparison run.
  """
  path = pathlib.Path(run_dir).expanduser().resolve()
  _require(path, COMPARISON_FILES, "comparison")
  paired = path / "E_paired.csv"
  return ComparisonRun(
      path=path, config=load_run_config(path),
      metrics=json.loads((path / "metrics.json").read_text(encoding="utf-8")),
      table=read_table(path / "E_table.csv"),
      paired=read_table(paired) if paired.is_file() else [],
      per_teaching=read_table(path / "E_per_teaching.csv"),
      teaching=runs.load_npz(path / "teaching.npz"),
      reproduction=runs.load_npz(path / "reproduction.npz"))


def limiter_index(run: ComparisonRun, limiter: str | bool | int) -> int:
  """The index along ``L`` of a limiter setting (``"off"``/``"on"``, a bool or an index).

  Raises:
    ValueError: if the run did not teach with that setting.
  """
  if isinstance(limiter, str):
    if limiter not in LIMITER_NAMES:
      raise ValueError(f"limiter {limiter!r}: use 'off' or 'on'")
    limiter = LIMITER_NAMES[limiter]
  if isinstance(limiter, bool):
    if limiter not in run.limiter:
      raise ValueError(f"{run.path}: no teachings with the limiter "
                       f"{tables.LIMITER_LABELS[limiter]} (settings {run.limiter_labels})")
    return run.limiter.index(limiter)
  if not 0 <= int(limiter) < len(run.limiter):
    raise ValueError(f"limiter index {limiter} out of range 0..{len(run.limiter) - 1}")
  return int(limiter)


def _check_teaching(run: ComparisonRun, k: int) -> int:
  if not 0 <= int(k) < run.n_teachings:
    raise ValueError(f"teaching {k} out of range: the run has teachings 0..{run.n_teachings - 1}")
  return int(k)


# ------------------------------------------------------------------ comparison: figures


def comparison_figures(run: ComparisonRun, teaching: int | None = None
                       ) -> dict[str, Figure]:
  """The run's five figures, redrawn from its saved arrays (as the run drew them).

  ``E_bars`` (mean ``E`` per method with 95 % CIs, limiter off and on),
  ``error_series_mean`` (``|θ_data − θ_rep|`` over time, mean and 25–75 % band over the
  tabulated teachings), ``error_series_teaching`` and ``teaching_joint_angles`` (one
  teaching: ``teaching``, default the run's ``experiment.plot_teaching``; the joint angles
  with the last limiter setting and the ALL, NONE, THETA reproductions),
  ``E_vs_deviation`` (``E`` against the teaching's magnitude ``D`` with the fits
  ``E = a + b·D``, recomputed from the arrays, so runs from before ``deviation_fit``
  draw it too), by the runs' own figure functions (:mod:`mjx_musc.report.figures`).
  """
  k = _check_teaching(run, run.config.experiment.plot_teaching if teaching is None
                      else teaching)
  names, limiter, valid, period = run.methods, run.limiter, run.valid, run.keyframe_period
  series = run.reproduction["E_series"]  # (L, N, M, T)
  counts = "/".join(str(int(v.sum())) for v in valid)
  li = len(limiter) - 1
  show = [m for m in ("ALL", "NONE", "THETA") if m in names]
  D = tables.deviation_deg(run.teaching["teaching_theta"], run.teaching["original_theta"])
  return {
      "E_bars": figures.e_bars_figure(run.table, names, limiter, counts),
      "error_series_mean": figures.error_series_figure(
          [series[i, valid[i]] for i in range(len(limiter))], names, limiter, period,
          band=True, title=f"|θ_data − θ_rep| per method, mean and 25–75 % band over "
          f"{counts} teachings"),
      "error_series_teaching": figures.error_series_figure(
          series[:, k], names, limiter, period, band=False,
          title=f"|θ_data − θ_rep| per method, teaching {k}"),
      "teaching_joint_angles": teaching_joint_angles_figure(run, k, li, methods=show),
      "E_vs_deviation": figures.deviation_figure(
          run.reproduction["E"], D, names, limiter, valid,
          tables.deviation_fits(run.reproduction["E"], D, names, limiter, valid)),
  }


def teaching_joint_angles_figure(run: ComparisonRun, teaching: int, limiter: str | bool | int,
                                 methods: Sequence[str] | None = None) -> Figure:
  """Joint angles of one teaching over time: ``θ_ref``, the original motion, the teaching
  ``θ_data`` and the reproductions ``θ_rep`` of ``methods`` (default every method)."""
  k, li = _check_teaching(run, teaching), limiter_index(run, limiter)
  names = run.methods
  methods = list(names if methods is None else methods)
  unknown = [m for m in methods if m not in names]
  if unknown:
    raise ValueError(f"methods {unknown} not in the run (it compared {names})")
  rep = run.reproduction["theta_rep"]
  return figures.teaching_figure(
      run.teaching["theta_ref"], run.teaching["original_theta"][li],
      run.teaching["teaching_theta"][li, k], {m: rep[li, k, names.index(m)] for m in methods},
      run.joint_names, run.keyframe_period,
      f"teaching {k}, limiter {run.limiter_labels[li]}")


def teaching_summary(run: ComparisonRun, teaching: int) -> list[dict[str, Any]]:
  """One teaching's rows of ``E_per_teaching.csv`` (limiter × method: ``E_deg``, the
  per-joint ``E``, the largest push, how far the teaching moved the arm), ranked (ties
  share a rank: :func:`mjx_musc.report.ranking.tie_ranks`)."""
  k = _check_teaching(run, teaching)
  rows = select(run.per_teaching, teaching=k)
  for label in run.limiter_labels:
    block = [r for r in rows if r["limiter"] == label]
    ranks = ranking.tie_ranks({r["method"]: r["E_deg"] for r in block})
    for r in block:
      r["rank"] = ranks[r["method"]]  # ties (the same E to 3 decimals) share a rank
  return rows


def teaching_figures(run: ComparisonRun, teaching: int,
                     limiter: str | bool | int | None = None) -> dict[str, Figure]:
  """One teaching in detail (``limiter``: the setting drawn where one is; default the last).

  Keys: ``joint_angles`` (every method's reproduction), ``error_series`` (per method,
  every limiter setting), ``external_force`` (the simulated human's push),
  ``tensions`` (true tensions in teaching; the limiter's ``f_max`` when it was on),
  ``compensation_terms`` (:func:`compensation_terms_figure`).
  """
  k = _check_teaching(run, teaching)
  li = limiter_index(run, len(run.limiter) - 1 if limiter is None else limiter)
  t, tch = run.time, run.teaching
  on = run.limiter[li]
  f_max = float(run.config.controller.limiter.f_max) if on else None
  label = f"teaching {k}, limiter {run.limiter_labels[li]}"
  figs = {
      "joint_angles": teaching_joint_angles_figure(run, k, li),
      "error_series": figures.error_series_figure(
          run.reproduction["E_series"][:, k], run.methods, run.limiter, run.keyframe_period,
          band=False, title=f"|θ_data − θ_rep| per method, teaching {k}"),
      "external_force": plotting.plot_external_force(
          t, tch["teaching_external_force"][li, k][None]),
      "tensions": plotting.plot_tensions(t, tch["teaching_tension"][li, k][None],
                                         run.muscle_names, f_max=f_max),
      "compensation_terms": compensation_terms_figure(run, k, li),
  }
  for name in ("external_force", "tensions"):
    figs[name].suptitle(f"{figs[name].get_suptitle()}: {label}")
  return figs


def compensation_terms_figure(run: ComparisonRun, teaching: int, limiter: str | bool | int
                              ) -> Figure:
  """The compensation terms of one teaching over time and the EST error behind ``Δl_h``.

  Panels: ``Δl_e`` (the limiter state recorded in teaching), ``Δl_h``, ``Δl_s`` (mm, one
  line per muscle; ALL sends ``l_ref + Δl_e + Δl_h + Δl_s``, without the muscles of
  ``experiment.excluded_muscles``) and ``|θ_est − θ_data|`` per joint (deg, ``θ_est =
  h_θ(f_data, l_data)``, the posture ``Δl_h`` and THETA use).
  """
  k, li = _check_teaching(run, teaching), limiter_index(run, limiter)
  t, tch = run.time, run.teaching
  fig = Figure(figsize=(10, 9), layout="constrained")
  axes = fig.subplots(4, 1, sharex=True)
  colors = plotting._colors(len(run.muscle_names))
  terms = [("Δl_e (limiter)", tch["teaching_delta_l_e"]), ("Δl_h (hardware)", tch["delta_l_h"]),
           ("Δl_s (software)", tch["delta_l_s"])]
  for ax, (name, x) in zip(axes, terms):
    for i, m in enumerate(run.muscle_names):
      ax.plot(t, 1e3 * x[li, k, :, i], color=colors[i], lw=1, label=m)
    ax.set_ylabel(f"{name} (mm)", fontsize="small")
    ax.grid(alpha=0.3)
  est = np.rad2deg(np.abs(tch["theta_est"][li, k] - tch["teaching_theta"][li, k]))
  jc = plotting._colors(len(run.joint_names))
  for j, name in enumerate(run.joint_names):
    axes[3].plot(t, est[:, j], color=jc[j], lw=1.2, label=name)
  axes[3].set_ylabel("|θ_est − θ_data| (deg)", fontsize="small")
  axes[3].grid(alpha=0.3)
  axes[3].legend(fontsize="x-small", ncol=len(run.joint_names))
  axes[3].set_xlabel("time (s)")
  handles, labels = axes[0].get_legend_handles_labels()
  fig.legend(handles, labels, loc="outside right upper", fontsize="x-small")
  fig.suptitle(f"compensation terms, teaching {k}, limiter {run.limiter_labels[li]}")
  return fig


# ---------------------------------------------------------------------------- sweeps


@dataclasses.dataclass(frozen=True)
class SweepRun:
  """A complete sweep run directory, loaded (:func:`load_sweep`).

  Attributes:
    path: the run directory.
    config: its ``config.yaml`` (:func:`load_run_config`).
    metrics: ``metrics.json`` (``axes``, ``points``, timings, excluded teachings).
    rows: ``sweep.csv``: one row per point × number of teachings × limiter × method.
    points: ``P`` dicts ``{axis key: value}`` (``sweep_points.csv``; point ``p`` is
      ``points[p]``).
    arrays: ``E.npz``: ``E (P, L, N, M)`` and ``E_per_joint (P, L, N, M, J)`` deg,
      ``valid (P, L, N)``, ``axis_names``, ``point_values (P, n_axes)``, ``methods``,
      ``limiter``.
  """

  path: pathlib.Path
  config: Any
  metrics: dict[str, Any]
  rows: list[dict[str, Any]]
  points: list[dict[str, float]]
  arrays: dict[str, np.ndarray]

  @property
  def axes(self) -> list[str]:
    return [str(a) for a in self.arrays["axis_names"]]

  @property
  def methods(self) -> list[str]:
    return [str(m) for m in self.arrays["methods"]]

  @property
  def limiter(self) -> list[bool]:
    return [bool(x) for x in self.arrays["limiter"]]

  @property
  def n_teachings(self) -> int:
    return int(self.config.experiment.n_teachings)

  @property
  def teaching_counts(self) -> list[int]:
    """The numbers of teachings tabulated (``experiment.teachings`` and ``N``)."""
    return sorted({int(r["n_teachings"]) for r in self.rows})

  @property
  def base(self) -> dict[str, float]:
    """Each axis's value in the base config (what the run's figures slice at)."""
    return {k: float(get_value(self.config, k)) for k in self.axes}


SWEEP_FILES = ("config.yaml", "metrics.json", "sweep.csv", "E.npz")


def load_sweep(run_dir: str | os.PathLike) -> SweepRun:
  """Load a complete ``mjx-musc experiment=sweep`` run directory.

  Raises:
    FileNotFoundError: no such directory.
    ConfigError: not complete, or not a sweep run (for the table of a multirun's jobs,
      ``mjx-musc-collect``'s ``sweep.csv``, use :func:`read_table`).
  """
  path = pathlib.Path(run_dir).expanduser().resolve()
  _require(path, SWEEP_FILES, "sweep")
  arrays = runs.load_npz(path / "E.npz")
  keys = [str(a) for a in arrays["axis_names"]]
  points = [dict(zip(keys, map(float, v))) for v in arrays["point_values"]]
  return SweepRun(path=path, config=load_run_config(path),
                  metrics=json.loads((path / "metrics.json").read_text(encoding="utf-8")),
                  rows=read_table(path / "sweep.csv"), points=points, arrays=arrays)


def _nearest(values: Iterable[float], target: float) -> float:
  return min(sorted(set(values)), key=lambda v: abs(v - target))


def slice_points(points: Sequence[Mapping[str, float]], axes: str | Sequence[str],
                 at: Mapping[str, float]) -> list[int]:
  """The points along ``axes`` with every other axis at (the grid value nearest) ``at``.

  Args:
    points: ``P`` dicts of axis values (a grid).
    axes: the axis (or axes) that vary.
    at: values of the other axes (missing ones: an error).

  Returns:
    Point indices, sorted by the varying axes' values.

  Raises:
    KeyError: naming an axis without a value in ``at``.
  """
  vary = [axes] if isinstance(axes, str) else list(axes)
  fixed = {}
  for key in points[0]:
    if key in vary:
      continue
    if key not in at:
      raise KeyError(f"slice_points: no value for the axis {key!r} (give it in `at`)")
    fixed[key] = _nearest((p[key] for p in points), float(at[key]))
  idx = [i for i, p in enumerate(points) if all(p[k] == v for k, v in fixed.items())]
  return sorted(idx, key=lambda i: tuple(points[i][a] for a in vary))


def _at(run: SweepRun, at: Mapping[str, float] | None) -> dict[str, float]:
  unknown = sorted(set(at or {}) - set(run.axes))
  if unknown:
    raise KeyError(f"{unknown}: not axes of the sweep (axes {run.axes})")
  return {**run.base, **(at or {})}


def sweep_axis_figures(run: SweepRun, at: Mapping[str, float] | None = None,
                       n_teachings: int | None = None) -> dict[str, Figure]:
  """``E`` (mean, 95 % CI) against each axis, a line per method, a panel per limiter.

  Args:
    run: the sweep.
    at: values of the other axes on each figure's slice (default the base config's; the
      nearest grid values are used). The run's own ``E_vs_<axis>.png`` are these with the
      defaults.
    n_teachings: statistics over the first ``n`` teachings (default all).

  Returns:
    ``{axis: figure}`` by :func:`mjx_musc.report.figures.e_against_axis_figure`.
  """
  n = run.n_teachings if n_teachings is None else int(n_teachings)
  if n not in run.teaching_counts:
    raise ValueError(f"n_teachings {n}: the sweep tabulated {run.teaching_counts}")
  at = _at(run, at)
  out = {}
  for axis in run.axes:
    ids = (slice_points(run.points, axis, at) if run.config.experiment.grid
           else sorted(range(len(run.points)), key=lambda p: run.points[p][axis]))
    others = {k: run.points[ids[0]][k] for k in run.axes if k != axis}
    note = ", ".join(f"{k}={v:g}" for k, v in others.items()) or "one axis"
    out[axis] = figures.e_against_axis_figure(run.rows, axis, ids, run.points, run.methods,
                                            run.limiter, n, note)
  return out


def e_grid(run: SweepRun, x_axis: str, y_axis: str, method: str, limiter: str, *,
           at: Mapping[str, float] | None = None, n_teachings: int | None = None,
           value: str = "mean_deg") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """One method's ``E`` statistic over two axes of a grid sweep.

  Returns:
    ``(x (nx,), y (ny,), values (ny, nx))`` with ``value`` (a ``sweep.csv`` column) of
    ``method`` with the limiter ``limiter`` (``"off"``/``"on"``), other axes at ``at``.
  """
  n = run.n_teachings if n_teachings is None else int(n_teachings)
  ids = slice_points(run.points, [x_axis, y_axis], _at(run, at))
  xs = sorted({run.points[i][x_axis] for i in ids})
  ys = sorted({run.points[i][y_axis] for i in ids})
  index = {r["point"]: r for r in select(run.rows, n_teachings=n, limiter=limiter,
                                         method=method)}
  if not index:
    raise ValueError(f"no rows for method {method!r}, limiter {limiter!r}, {n} teachings")
  grid = np.full((len(ys), len(xs)), np.nan)
  for i in ids:
    p = run.points[i]
    grid[ys.index(p[y_axis]), xs.index(p[x_axis])] = float(index[i][value])
  return np.asarray(xs), np.asarray(ys), grid


def e_heatmap_figure(run: SweepRun, x_axis: str, y_axis: str, *, limiter: str = "on",
                     methods: Sequence[str] | None = None,
                     at: Mapping[str, float] | None = None, n_teachings: int | None = None,
                     relative_to: str | None = None) -> Figure:
  """Mean ``E`` of each method over two axes (a panel per method, a shared colour scale).

  ``relative_to`` (e.g. ``"NONE"``) draws the ratio ``E_method / E_reference`` instead
  (below 1: the method beats the reference at that point).
  """
  methods = list(run.methods if methods is None else methods)
  fig = Figure(figsize=(3.2 * len(methods) + 1.0, 3.4), layout="constrained")
  axes = fig.subplots(1, len(methods), squeeze=False)[0]
  maps = []
  for m in methods:
    xs, ys, g = e_grid(run, x_axis, y_axis, m, limiter, at=at, n_teachings=n_teachings)
    if relative_to is not None:
      g = g / e_grid(run, x_axis, y_axis, relative_to, limiter, at=at,
                     n_teachings=n_teachings)[2]
    maps.append(g)
  finite = np.concatenate([g[np.isfinite(g)] for g in maps] + [np.zeros(0)])
  vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
  image = None
  for ax, m, g in zip(axes, methods, maps):
    image = ax.imshow(g, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
    ax.set_xticks(np.arange(len(xs)), [f"{v:g}" for v in xs], fontsize="small")
    ax.set_yticks(np.arange(len(ys)), [f"{v:g}" for v in ys], fontsize="small")
    for (iy, ix), v in np.ndenumerate(g):
      ax.text(ix, iy, f"{v:.2f}", ha="center", va="center", fontsize="x-small", color="w")
    ax.set_title(m, fontsize="medium")
    ax.set_xlabel(x_axis, fontsize="small")
  axes[0].set_ylabel(y_axis, fontsize="small")
  what = f"E / E_{relative_to}" if relative_to else "mean E (deg)"
  fig.colorbar(image, ax=list(axes), label=what)
  n = run.n_teachings if n_teachings is None else n_teachings
  fig.suptitle(f"{what}, limiter {limiter}, {n} teachings", fontsize="medium")
  return fig


def e_vs_teachings_figure(run: SweepRun, point: int, methods: Sequence[str] | None = None
                          ) -> Figure:
  """``E`` (mean, 95 % CI) over the first ``n`` teachings against ``n``, at one point.

  The CIs narrow as teachings are added (teaching ``i`` is the same for every ``n``).
  """
  if not 0 <= point < len(run.points):
    raise ValueError(f"point {point} out of range 0..{len(run.points) - 1}")
  methods = list(run.methods if methods is None else methods)
  counts = run.teaching_counts
  fig = Figure(figsize=(5.0 * len(run.limiter), 3.8), layout="constrained")
  axes = fig.subplots(1, len(run.limiter), squeeze=False)[0]
  colors = plotting._colors(len(run.methods))
  for ax, on in zip(axes, run.limiter):
    label = tables.LIMITER_LABELS[on]
    for m in methods:
      rows = sorted(select(run.rows, point=point, limiter=label, method=m),
                    key=lambda r: r["n_teachings"])
      figures.e_errorbar(ax, np.asarray(counts, float), rows,
                        colors[run.methods.index(m)], m)
    ax.set_xscale("log", base=2)
    ax.set_xticks(counts, [str(c) for c in counts])
    figures.label_panel(ax, label, "number of teachings n")
  values = ", ".join(f"{k}={v:g}" for k, v in run.points[point].items())
  figures.finish_e_figure(fig, axes, f"E over the first n teachings, point {point} ({values})")
  return fig


# --------------------------------------------------------------------- show and save


def figure_png(fig: Figure, *, dpi: int = 100) -> bytes:
  """``fig`` as PNG bytes."""
  buf = io.BytesIO()
  fig.savefig(buf, format="png", dpi=dpi)
  return buf.getvalue()


def show(*figs: Figure | Mapping[str, Figure], dpi: int = 100) -> None:
  """Display figures (or dicts of them) in Jupyter as PNG images; elsewhere nothing.

  The figures are pyplot-free :class:`~matplotlib.figure.Figure` objects, so Jupyter does
  not draw them by itself whatever the Matplotlib backend.
  """
  try:
    from IPython import get_ipython
    from IPython.display import Image, display
  except ImportError:
    return
  if get_ipython() is None:
    return
  for f in figs:
    for fig in (f.values() if isinstance(f, Mapping) else [f]):
      display(Image(data=figure_png(fig, dpi=dpi)))


def run_video(run_dir: str | os.PathLike) -> tuple[pathlib.Path | None, str]:
  """The run's video (``video/video.mp4``, the comparison's rendered teaching) and what
  its ``metrics.json`` says of it: ``(path, message)``; ``path`` is ``None`` where the run
  made none (rendering disabled or no OpenGL backend: the message says which)."""
  run_dir = pathlib.Path(run_dir)
  try:
    info = json.loads((run_dir / "metrics.json").read_text()).get("video", {})
  except (OSError, json.JSONDecodeError):
    info = {}
  path = run_dir / "video" / "video.mp4"
  message = info.get("message", "no video recorded in metrics.json")
  return (path if path.is_file() else None), message


def show_video(path: str | os.PathLike | None, message: str = "", *, width: int = 960
               ) -> None:
  """Display an MP4 inline in Jupyter (embedded, so the notebook plays it anywhere);
  elsewhere, or without a video, print the path or ``message``."""
  try:
    from IPython import get_ipython
    from IPython.display import Video, display
  except ImportError:
    get_ipython = None
  if path is None or get_ipython is None or get_ipython() is None:
    print(path if path is not None else message)
    return
  display(Video(str(path), embed=True, width=width, html_attributes="controls loop"))


def save_figures(figs: Mapping[str, Figure], out_dir: str | os.PathLike, *, prefix: str = "",
                 suffix: str = ".png") -> list[pathlib.Path]:
  """Write ``{name: figure}`` as ``<out_dir>/<prefix><name><suffix>`` (atomically);
  returns the paths."""
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  return [plotting.save_figure(fig, out / f"{prefix}{name.replace('/', '_')}{suffix}")
          for name, fig in figs.items()]
