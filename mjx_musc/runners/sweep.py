"""Parameter sweeps of the comparison experiment in one compiled program.

``mjx-musc experiment=sweep`` (:func:`run_sweep`) replays the comparison (paper §IV-B) at
every point of a grid of traced parameters — ``f_max``, ``K``, ``f_bias``, force scale,
friction, elastic degradation, sensor noise (:data:`SWEEP_AXES`) — and
tabulates ``E`` per point, limiter setting and method. All points run as one batch
(:func:`mjx_musc.protocol.teaching.sweep_teach_and_reproduce`): parameters are traced arrays
with a leading point axis, so the rollout program is compiled once whatever the number
of points, as in MuJoCo Playground's ``vmap`` over ``in_axes`` trees. The number of
teachings is an axis for free: ``E`` over the first ``n`` teachings (teaching ``i`` is
the same for every ``N``). Axes that change shapes or the body model (MAE size, training
data, the motion) are Hydra multirun jobs, one such sweep per job.

Stages:

1. load the body, the base parameters and the motion; build every point's parameters
   (each point's config is the base config with the point's values, built by
   :func:`mjx_musc.sim.params.sim_params`, so a point equals a comparison run with the same
   overrides and the same body model);
2. the body model, once (trained on the base config, loaded, or exact);
3. teach and reproduce at every point (same pushes and noise draws everywhere);
4. ``sweep.csv``: one tidy long-format row per point × number of teachings × limiter ×
   method (the axes' values, ``n``, mean, std, 95 % CI, median, rank with the
   comparison's ties, ratios to NONE / THETA with paired bootstrap 95 % CIs);
   ``sweep_points.csv`` (point → values, left-out teachings); ``E.npz`` (``E`` and
   per-joint ``E`` of every teaching, no pickle);
5. figures ``E_vs_<axis>.png``: ``E`` against each axis per method (other axes at the
   values nearest their base config values).

A teaching with NaN/inf at a point is left out of that point's statistics (paired over
methods) and listed with the point's values; a point whose rollouts all failed gets
``n = 0`` rows with NaN statistics, so one unstable corner never ends the sweep.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import itertools
import pathlib
import sys
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from mjx_musc import runs
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.protocol import compensation, learned, teaching
from mjx_musc.report import plotting, sanity
from mjx_musc.report.figures import (axis_slice, e_against_axis_figure, e_errorbar,
                                     finish_e_figure, label_panel)
from mjx_musc.report.ranking import identical_commands
from mjx_musc.report.sanity import physics_reports
from mjx_musc.report.tables import LIMITER_LABELS, deviation_deg, error_sources, sweep_table
from mjx_musc.runners.body_models import body_model_for, body_model_label, trains_mae
from mjx_musc.runners.comparison import (ComparisonExperimentConfig, ComparisonRunConfig,
                                         comparison_methods,
                                         load_setup, nonfinite_teachings, teaching_pushes,
                                         validate_comparison)
from mjx_musc.runners.lifecycle import start_run
from mjx_musc.runners.mae import TRAIN_STAGES
from mjx_musc.schema import get_value, suggest
from mjx_musc.sim import simulate
from mjx_musc.sim.body import Body
from mjx_musc.sim.params import RealismConfig, SimParams, sim_params

# --------------------------------------------------------------------------- config


#: Sweep axes that are traced parameters (vmapped in one compiled program). Other keys
#: change shapes or the body model: sweep them as Hydra multirun jobs (``-m``).
SWEEP_AXES: tuple[str, ...] = (
    "controller.stiffness", "controller.f_bias", "controller.limiter.f_max",
    "controller.limiter.c_minus_mm", "controller.limiter.c_plus_mm",
    "controller.limiter.c_gain_mm", "realism.joint_friction", "realism.joint_friction_velocity",
    "realism.tendon_friction", "realism.tendon_friction_velocity", "realism.sensor_noise_std",
    "realism.sensor_bias", "realism.elastic_degradation", "experiment.teaching.force_scale")


def _default_axes() -> dict[str, Any]:
  return {"controller": {"limiter": {"f_max": [60.0, 80.0, 100.0, 150.0]},
                         "stiffness": [2.5e4, 5.0e4, 1.0e5, 2.0e5]},
          "experiment": {"teaching": {"force_scale": [0.5, 1.0, 1.5, 2.0]}}}


@dataclasses.dataclass
class SweepExperimentConfig(ComparisonExperimentConfig):
  """A parameter sweep of the comparison experiment (:mod:`mjx_musc.runners.sweep`).

  Every point replays the comparison (same motion, pushes and noise draws, the body
  model trained once on the base config or loaded) with its parameter values; all points
  run as one batch through one compiled program.

  Attributes:
    kind: ``sweep``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    axes: nested mapping of config keys (:data:`SWEEP_AXES`) to value lists, e.g.
      ``{controller: {limiter: {f_max: [60, 100]}}}`` for ``controller.limiter.f_max``.
    grid: ``true``: every combination of the axes' values; ``false``: the ``k``-th values
      of all axes together (equal lengths).
    teachings: also tabulate ``E`` over the first ``n`` teachings for each ``n`` here
      (the number-of-teachings axis; each ``n <= n_teachings``); ``n_teachings`` itself
      is always included.
  """

  kind: Literal["sweep"] = "sweep"  # type: ignore[assignment]
  name: str = "sweep"
  n_teachings: int = 64
  axes: dict[str, Any] = dataclasses.field(default_factory=_default_axes)
  grid: bool = True
  teachings: list[int] = dataclasses.field(default_factory=lambda: [4, 16])


@dataclasses.dataclass
class SweepRunConfig(ComparisonRunConfig):
  """Top-level config of a sweep run (``mjx-musc experiment=sweep``): a comparison with
  its ``experiment`` a :class:`SweepExperimentConfig` (so the comparison's setup and
  checks apply; the field order, hence ``config.yaml``, is the comparison's)."""

  experiment: SweepExperimentConfig = dataclasses.field(default_factory=SweepExperimentConfig)


def sweep_axes(axes: Mapping[str, Any], prefix: str = "experiment.axes", *,
               distinct: bool = True, _path: str = "") -> dict[str, list[float]]:
  """The sweep axes as ``{dotted key: values}`` from their nested mapping.

  Args:
    prefix: where the mapping sits in the config (the errors name ``<prefix>.<key>``;
      ``experiment.conditions`` of LEARNED's training mixture uses the same axes).
    distinct: each axis's values must be distinct (a grid); zipped axes
      (``grid=false``) may repeat a value, their points must differ
      (:func:`validate_sweep`).

  Raises:
    ConfigError: naming an axis that is not a traced parameter (:data:`SWEEP_AXES`) or
      whose values are not a non-empty list of (distinct) numbers.
  """
  flat: dict[str, list[float]] = {}
  for key, value in axes.items():
    where, path = f"{prefix}.{key}", f"{_path}{key}"
    if isinstance(value, Mapping):
      flat.update(sweep_axes(value, where, distinct=distinct, _path=f"{path}."))
      continue
    if path not in SWEEP_AXES:
      raise ConfigError(f"{where}: not a sweepable parameter{suggest(path, SWEEP_AXES)}; "
                        f"axes vmapped in one program are {list(SWEEP_AXES)} (keys that "
                        "change shapes or the body model, e.g. experiment.n_teachings or "
                        "experiment.mae.network.hidden_sizes, are Hydra multirun jobs: "
                        "mjx-musc -m ...)")
    if (not isinstance(value, (list, tuple)) or not value
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
      raise ConfigError(f"{where}: expected a non-empty list of numbers, got {value!r}")
    if distinct and len(set(value)) != len(value):
      raise ConfigError(f"{where}: values must be distinct, got {list(value)}")
    flat[path] = [float(v) for v in value]
  return flat


def validate_sweep(cfg: SweepRunConfig) -> SweepRunConfig:
  """Range checks of a sweep config (those of the comparison, then the axes).

  Raises:
    ConfigError: naming the field.
  """
  validate_comparison(cfg)
  e = cfg.experiment
  axes = sweep_axes(e.axes, distinct=e.grid)
  if not axes:
    raise ConfigError("experiment.axes: list at least one parameter axis")
  if not e.grid and len({len(v) for v in axes.values()}) > 1:
    raise ConfigError(f"experiment.axes: with experiment.grid=false every axis needs the same "
                      f"number of values, got {({k: len(v) for k, v in axes.items()})}")
  if not e.grid:
    zipped = list(zip(*axes.values()))
    twice = sorted({p for p in zipped if zipped.count(p) > 1})
    if twice:
      raise ConfigError(f"experiment.axes: zipped points must be distinct; "
                        f"{dict(zip(axes, twice[0]))} is listed twice")
  for n in e.teachings:
    if int(n) != n or not 0 < n <= e.n_teachings:
      raise ConfigError(f"experiment.teachings: each must be in [1, n_teachings = "
                        f"{e.n_teachings}], got {n}")
  return cfg



def sweep_stages(cfg: SweepRunConfig) -> list[str]:
  """The sweep's stages, in order (the MAE's when it trains one)."""
  return (["load"] + (list(TRAIN_STAGES) if trains_mae(cfg.experiment) else [])
          + ["teach", "table", "plot"])


def _banner(cfg: SweepRunConfig, where: str) -> str:
  exp = cfg.experiment
  axes = sweep_axes(exp.axes, distinct=exp.grid)
  n_points = len(sweep_points(axes, grid=exp.grid))
  shape = " × ".join(f"{k} [{len(v)}]" for k, v in axes.items())
  return (f"mjx-musc {exp.name}: {n_points} points ({shape}"
          f"{'' if exp.grid else ', zipped'}) × "
          f"{exp.n_teachings} teachings × {len(exp.limiter)} limiter setting(s) × "
          f"{len(comparison_methods(exp))} methods, on {where}")


# ------------------------------------------------------------------------ the points


def sweep_points(axes: Mapping[str, Sequence[float]], *, grid: bool = True
                 ) -> list[dict[str, float]]:
  """The sweep's points: every combination of the axes' values (``grid``), or the
  ``k``-th values of every axis together.

  Args:
    axes: ``{dotted config key: values}`` (:func:`sweep_axes`).
    grid: Cartesian product (first axis slowest) or zip.

  Returns:
    ``P`` dicts ``{key: value}``.
  """
  keys = list(axes)
  combos = itertools.product(*axes.values()) if grid else zip(*axes.values())
  return [dict(zip(keys, map(float, c))) for c in combos]


def point_config(cfg: SweepRunConfig, values: Mapping[str, float]) -> SweepRunConfig:
  """A copy of ``cfg`` with the point's ``{dotted key: value}`` set."""
  out = copy.deepcopy(cfg)
  for key, value in values.items():
    *path, leaf = key.split(".")
    node = out
    for part in path:
      node = getattr(node, part)
    if not hasattr(node, leaf):
      raise ConfigError(f"experiment.axes.{key}: no such config key")
    setattr(node, leaf, float(value))
  return out


def stack_params(trees: Sequence[SimParams]) -> SimParams:
  """``P`` parameter sets → one with leaves ``(P, ...)``."""
  return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def point_params(body: Body, cfg: SweepRunConfig, points: Sequence[Mapping[str, float]]
                 ) -> tuple[SimParams, SimParams]:
  """Every point's simulated hardware and the robot's nominal controller constants.

  Each is :func:`mjx_musc.sim.params.sim_params` of the point's config (the same code path
  as a comparison run with those overrides), stacked along a leading axis ``P``.

  Raises:
    ConfigError: naming the point and the field of a bad value.
  """
  hw, nominal = [], []
  for values in points:
    c = point_config(cfg, values)
    try:
      hw.append(sim_params(body, c.controller, c.realism,
                           force_scale=c.experiment.teaching.force_scale))
      nominal.append(sim_params(body, c.controller, RealismConfig(enabled=False)))
    except ConfigError as e:
      raise ConfigError(f"experiment.axes: the point {dict(values)}: {e}") from None
  return stack_params(hw), stack_params(nominal)


def point_result(result: teaching.TeachingResult, p: int) -> teaching.TeachingResult:
  """The :class:`~mjx_musc.protocol.teaching.TeachingResult` of point ``p`` of a sweep's result."""
  first = lambda tree: jax.tree.map(lambda x: x[p], tree)
  return result.replace(original=result.original.replace(l_ref=result.original.l_ref[p]),
                        teaching=first(result.teaching),
                        original_theta=result.original_theta[p], terms=first(result.terms),
                        theta_rep=result.theta_rep[p], tension_rep=result.tension_rep[p],
                        error=first(result.error))


def valid_teachings(result: teaching.TeachingResult, names: Sequence[str], limiter: Sequence[bool]
                    ) -> tuple[np.ndarray, list[dict[str, Any]]]:
  """``(P, L, N)`` teachings kept at each point, and the left-out ones (with the point).

  A point whose original motion is non-finite keeps none of its teachings.
  """
  n_pt = result.theta_rep.shape[0]
  valid = np.zeros(result.theta_rep.shape[:3], bool)
  excluded: list[dict[str, Any]] = []
  for p in range(n_pt):
    try:
      bad, where = nonfinite_teachings(point_result(result, p), names)
    except NonFiniteRolloutError as e:
      excluded.append({"point": p, "original_motion": str(e)})
      continue
    valid[p] = ~bad
    for rec in where:
      rec["limiter"] = LIMITER_LABELS[bool(limiter[rec.pop("limiter_index")])]
      excluded.append({"point": p, **rec})
  return valid, excluded


def teaching_counts(n_teachings: int, subsets: Sequence[int]) -> list[int]:
  """The numbers of teachings tabulated: the subsets and ``N``, increasing."""
  return sorted({int(n) for n in subsets} | {int(n_teachings)})


# ------------------------------------------------------------------------- the run


def run_sweep(cfg: SweepRunConfig | Mapping[str, Any], *,
              overrides: Sequence[str] | None = None, verbose: bool = True) -> pathlib.Path:
  """Run a parameter sweep of the comparison (module docstring); write a run directory.

  Args:
    cfg: a :class:`SweepRunConfig`, or a dict / composed Hydra config.
    overrides: the command-line overrides, recorded in ``overrides.yaml``.
    verbose: print progress and a summary.

  Returns:
    The run directory (holding ``COMPLETE``).

  Raises:
    ConfigError: bad config (before any directory is made), e.g. an axis that is not a
      traced parameter or a value out of range at some point.
  """
  started = start_run(cfg, schema=SweepRunConfig, validate=validate_sweep, stages=sweep_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started  # run.resume=true and this run is complete already
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment
  methods = compensation.get_methods(comparison_methods(exp))
  names = [m.name for m in methods]
  limiter = [bool(x) for x in exp.limiter]
  axes = sweep_axes(exp.axes, distinct=exp.grid)
  points = sweep_points(axes, grid=exp.grid)
  counts = teaching_counts(exp.n_teachings, exp.teachings)
  with progress.stage("load", "loading body, parameters, points and the motion") as st:
    setup = load_setup(cfg)
    hw, nominal = point_params(setup.body, cfg, points)
    st.note = f"{setup.note}; {len(points)} parameter points"

  metrics: dict[str, Any] = {"experiment": exp.name, "backend": started.platform,
                             "device": started.device, "rollout_backend": backend,
                             "devices": jax.local_device_count(), "points": len(points),
                             "axes": axes, "grid": exp.grid}
  with started.run_dir() as run:
    model = body_model_for(run, started, setup, metrics)
    metrics["body_model"] = body_model_label(exp)
    spec = setup.spec
    per_point = len(limiter) * (1 + exp.n_teachings * (1 + len(methods)))
    n_roll = len(points) * per_point
    with progress.stage("teach", f"{len(points)} points × (original, {exp.n_teachings} "
                        f"teachings × {len(limiter)} and their reproductions): {n_roll} "
                        f"rollouts of {exp.motion.duration:g} s") as st:
      pushes, k_noise = teaching_pushes(exp)
      compiled0 = simulate.rollout_programs_compiled()
      result = teaching.sweep_teach_and_reproduce(
          setup.body, hw, nominal, model, setup.theta_ref, pushes, methods,
          limiter_enabled=limiter, key=k_noise, spec=spec, chunk=exp.batch_size,
          muscle_mask=setup.mask, time_chunk=exp.time_chunk, say=progress.say,
          backend=backend, learned=setup.learned)
      steps = n_roll * spec.physics_steps
      run_s = result.seconds["teaching"] + result.seconds["reproduction"]
      metrics["teaching"] = {"seconds": result.seconds, "rollouts": n_roll,
                             "physics_steps": steps,
                             "physics_steps_per_s": steps / max(run_s, 1e-9),  # compiles in
                             "rollout_programs_compiled":
                                 simulate.rollout_programs_compiled() - compiled0}
      st.note = ", ".join(f"{k} {v:.1f} s" for k, v in result.seconds.items())
      if setup.learned is not None:  # where LEARNED fell back to ALL-O, per point
        labels = [LIMITER_LABELS[bool(on)] for on in limiter]
        reports = [learned.fallback_report(setup.learned, result.learned_fallback[p], labels)
                   for p in range(len(points))]
        metrics["learned_fallback"] = reports
        progress.say(f"      {reports[0]['message']} (point 0; every point: metrics.json "
                     f"learned_fallback)" if len(points) > 1 else f"      {reports[0]['message']}")
      sanity.record_point_sanity(
          [physics_reports(setup.body, original_tension=result.original_tension[p],
                           original_theta=result.original_theta[p],
                           theta_ref=result.original.theta_ref,
                           teaching_tension=result.teaching["tension"][p],
                           original_path_length=result.original_path_length[p],
                           teaching_theta=result.teaching["theta"][p],
                           teaching_path_length=result.teaching["tendon_length"][p],
                           f_ref=result.original.f_ref)
           for p in range(len(points))],
          metrics=metrics, say=progress.say, mjcf=cfg.body.mjcf,
          save=lambda m: run.write_json("metrics.json", m),
          fail=cfg.run.physics_check == "fail")

    with progress.stage("table", "sweep table, per-teaching E") as st:
      valid, excluded = valid_teachings(result, names, limiter)
      if excluded:
        progress.say(f"      WARNING: {len(excluded)} teaching(s)/point(s) with NaN/inf left "
                     f"out of the statistics: {excluded[:5]}")
      identical = [identical_commands(methods, jax.tree.map(lambda x: x[p], result.terms),
                                      valid[p]) for p in range(len(points))]
      rows = sweep_table(result.error.E, valid, names, limiter, points, counts, identical)
      deviation = deviation_deg(result.teaching["theta"], result.original_theta)
      label_index = {LIMITER_LABELS[on]: li for li, on in enumerate(limiter)}
      for r in rows:  # the regime study's x axis (mean D) and its job axis (body model)
        keep = valid[r["point"], label_index[r["limiter"]], :r["n_teachings"]]
        d = deviation[r["point"], label_index[r["limiter"]], :r["n_teachings"]][keep]
        r["deviation_deg"] = float(d.mean()) if d.size else float("nan")
        r["body_model"] = metrics["body_model"]
      run.write_csv("sweep.csv", rows)
      n_valid = valid.sum(axis=(1, 2))
      run.write_csv("sweep_points.csv", [
          {"point": p, **pt, "valid_teachings": int(n_valid[p]),
           "excluded_teachings": int(valid[p].size - n_valid[p])}
          for p, pt in enumerate(points)])
      # What the errors are made of (mjx-musc-regime's error-source columns).
      sources = error_sources(
          result.teaching["theta"], result.terms.theta_est, result.original_theta,
          result.original.theta_ref,
          result.theta_rep[:, :, :, names.index("THETA")] if "THETA" in names else None)
      run.save_npz("E.npz", {
          "E": result.error.E, "E_per_joint": result.error.per_joint, "valid": valid,
          "axis_names": np.asarray(list(axes)),
          "point_values": np.asarray([[pt[k] for k in axes] for pt in points]),
          "methods": np.asarray(names), "limiter": np.asarray(limiter),
          "deviation_deg": deviation, **sources})
      metrics["excluded"] = excluded
      st.note = "sweep.csv, sweep_points.csv, E.npz"

    with progress.stage("plot", "E against each axis") as st:
      base = {k: float(get_value(cfg, k)) for k in axes}
      files = []
      for axis in axes:
        ids = axis_slice(points, axis, base, exp.grid)
        others = {k: points[ids[0]][k] for k in axes if k != axis}
        note = ("others: " + ", ".join(f"{k}={v:g}" for k, v in others.items())
                if exp.grid and others else ("axes zipped" if others else "one axis"))
        fig = e_against_axis_figure(rows, axis, ids, points, names, limiter,
                                    exp.n_teachings, note)
        name = f"E_vs_{axis}.png"
        plotting.save_figure(fig, run.file(name))
        files.append(name)
      st.note = ", ".join(files)

    started.write_metrics(run, metrics)

  if verbose:
    best: dict[str, dict[str, int]] = {}
    winners: dict[tuple[str, int], list[str]] = {}
    for r in rows:
      if r["n_teachings"] == exp.n_teachings and r["rank"] == 1:
        winners.setdefault((r["limiter"], r["point"]), []).append(r["method"])
    for (label, _), group in winners.items():  # tied winners count once, as a group
      key = " ≈ ".join(group)
      best.setdefault(label, {}).setdefault(key, 0)
      best[label][key] += 1
    print()
    for label, wins in best.items():
      print(f"limiter {label}: most accurate method per point: "
            + ", ".join(f"{m} at {k}/{len(points)}" for m, k in
                        sorted(wins.items(), key=lambda kv: -kv[1])))
    print(f"done in {metrics['total_s']:.1f} s: {run.path}")
  return run.path


# ------------------------------------------------------- multirun jobs: one table


def _job_value(text: str) -> Any:
  try:
    return float(text)
  except ValueError:
    return text


def job_axes(jobs: Sequence[runs.SweepJob]) -> list[str]:
  """The override keys whose values differ between the jobs of a multirun (the job
  axes; ``run.*`` and ``hydra.*`` keys are bookkeeping, not axes)."""
  values: dict[str, set[str]] = {}
  for job in jobs:
    for o in job.overrides:
      key, _, val = o.partition("=")
      if not key.startswith(("run.", "hydra.", "+run.", "+hydra.")):
        values.setdefault(key.lstrip("+~"), set()).add(val)
  keys = [k for k, v in values.items() if len(v) > 1]
  return keys or list(values)


def collect_sweep(sweep_dir: str | pathlib.Path, *, write: bool = True
                  ) -> tuple[list[dict[str, Any]], list[runs.SweepJob]]:
  """One tidy long-format table from every completed job of an ``mjx-musc -m`` sweep.

  Each completed job contributes its own table once (``sweep.csv`` of a sweep job,
  ``E_table.csv`` of a comparison job), its rows prefixed with ``job`` and the job axes'
  values (:func:`job_axes`); unfinished and failed jobs contribute nothing and are
  returned, so a partial sweep never mixes in partial results. With ``write`` the table
  goes to ``<sweep_dir>/sweep.csv`` (atomically) and, where every job has one row per
  limiter × method (comparison jobs), ``E_vs_<axis>.png`` for each job axis.

  Returns:
    ``(rows, incomplete jobs)``.

  Raises:
    ConfigError: if ``sweep_dir`` holds no job, or a completed job holds no table.
  """
  sweep_dir = pathlib.Path(sweep_dir)
  if not sweep_dir.is_dir():
    raise ConfigError(f"{sweep_dir}: not a directory")
  jobs = runs.sweep_jobs(sweep_dir)
  if not jobs:
    raise ConfigError(f"{sweep_dir}: no mjx-musc jobs (sub-directories with config.yaml)")
  keys = job_axes(jobs)
  rows: list[dict[str, Any]] = []
  done = [j for j in jobs if j.complete]
  for job in done:
    table = next((job.path / n for n in ("sweep.csv", "E_table.csv")
                  if (job.path / n).is_file()), None)
    if table is None:
      raise ConfigError(f"{job.path}: complete, but holds neither sweep.csv nor E_table.csv")
    given = dict(o.lstrip("+").partition("=")[::2] for o in job.overrides)
    with open(table, newline="") as f:
      for r in csv.DictReader(f):
        rows.append({"job": job.path.name, **{k: _job_value(given.get(k, "")) for k in keys},
                     **{k: _job_value(v) for k, v in r.items()}})
  if write and rows:
    runs.write_csv(sweep_dir / "sweep.csv", rows)
    _job_figures(sweep_dir, rows, keys)
  return rows, [j for j in jobs if not j.complete]


def _job_figures(sweep_dir: pathlib.Path, rows: Sequence[Mapping[str, Any]],
                 keys: Sequence[str]) -> None:
  if any("point" in r for r in rows):
    return  # jobs that are sweeps themselves: their own figures, the table here
  methods = list(dict.fromkeys(r["method"] for r in rows))
  limiter = list(dict.fromkeys(r["limiter"] for r in rows))
  colors = plotting._colors(len(methods))
  for key in keys:
    values = list(dict.fromkeys(r[key] for r in rows))
    numeric = all(isinstance(v, float) for v in values)
    values = sorted(values) if numeric else values
    x = np.asarray(values if numeric else range(len(values)), float)
    fig = Figure(figsize=(5.0 * len(limiter), 3.8), layout="constrained")
    axes = fig.subplots(1, len(limiter), squeeze=False)[0]
    for ax, label in zip(axes, limiter):
      for mi, m in enumerate(methods):
        by = {r[key]: r for r in rows if r["limiter"] == label and r["method"] == m}
        if len(by) != len(values):
          continue
        e_errorbar(ax, x, [by[v] for v in values], colors[mi], m)
      if not numeric:
        ax.set_xticks(x, [str(v) for v in values], rotation=20, fontsize="small")
      label_panel(ax, label, key)
    finish_e_figure(fig, axes, f"E against {key} (one job per value)")
    plotting.save_figure(fig, sweep_dir / f"E_vs_{key.replace('/', '_')}.png")


def collect_main(argv: Sequence[str] | None = None) -> int:
  """``mjx-musc-collect SWEEP_DIR``: the tidy table of a multirun's completed jobs."""
  import argparse

  parser = argparse.ArgumentParser(prog="mjx-musc-collect", description=collect_main.__doc__)
  parser.add_argument("sweep_dir", help="hydra.sweep.dir of an mjx-musc -m sweep")
  args = parser.parse_args(argv)
  try:
    rows, incomplete = collect_sweep(args.sweep_dir)
  except ConfigError as e:
    print(f"mjx-musc-collect: {e}", file=sys.stderr)
    return 2
  jobs = len({r["job"] for r in rows})
  print(f"{len(rows)} rows from {jobs} completed job(s) -> {pathlib.Path(args.sweep_dir) / 'sweep.csv'}")
  if incomplete:
    print(f"not included (unfinished or failed; rerun the sweep with run.resume=true): "
          f"{[str(j.path) for j in incomplete]}")
  return 0 if rows else 1


if __name__ == "__main__":
  raise SystemExit(collect_main())
