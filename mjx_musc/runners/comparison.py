"""The comparison experiment (paper §IV-B): every compensation method over many teachings.

:func:`run_comparison` is what ``mjx-musc`` runs by default (from a notebook:
``run_comparison(load_config([]))``). Stages, each printed with its wall time:

1. load the body and the simulated hardware (realism knobs as configured);
2. the robot's body model: train the MAE (collect, train, evaluate — as
   ``experiment=mae``; ``checkpoint/`` in this run) or load ``experiment.mae.checkpoint``,
   or the exact nominal body (``experiment.body_model=exact``);
3. teach and reproduce (:func:`mjx_musc.protocol.teaching.teach_and_reproduce`): the original
   14 s motion by CTRL, ``N`` teachings under random pushes with the limiter off and on,
   the compensation terms, and every method's reproduction without force;
4. the ``E`` table — mean, standard deviation and 95 % confidence interval (Student t),
   median, rank (tie-aware: :mod:`mjx_musc.report.ranking`) and the ratios ``E_m/E_NONE`` and
   ``E_m/E_THETA`` with paired bootstrap 95 % CIs over teachings per method × limiter —
   as ``E_table.csv``, ``E_table.md`` and on the terminal; paired differences to ALL
   over the same teachings (``E_paired.csv``); per-teaching ``E`` and the teaching's
   magnitude ``D`` (``deviation_deg``: mean over keyframes of ``‖θ_data − θ_orig‖₂``) in
   ``E_per_teaching.csv``, and per method the fit ``E = a + b·D`` in ``metrics.json``
   (``deviation_fit``); arrays in ``teaching.npz`` and ``reproduction.npz``;
5. figures: ``|θ_data − θ_rep|`` over time per method for one teaching and as the mean
   with a band over teachings, ``E`` bars with CIs (limiter off and on), the joint angles
   of one teaching, ``E`` against ``D`` with the fits (``E_vs_deviation.png``).

A teaching whose rollouts hold NaN/inf (in teaching, or in any method's reproduction)
is left out of every method's statistics — paired, so the methods stay comparable — and
named in ``metrics.json`` and on the terminal; it is never averaged in.

The experiment's config (:class:`ComparisonRunConfig`, ``configs/experiment/comparison.yaml``)
and its range checks (:func:`validate_comparison`) are here, beside the runner. Its protocol
groups sit beside their components (:class:`~mjx_musc.protocol.teaching.MotionConfig` and
``TeachingConfig`` in :mod:`mjx_musc.protocol.teaching`, ``OracleConfig`` in
:mod:`~mjx_musc.protocol.oracle`, ``DemonstrationsConfig`` in
:mod:`~mjx_musc.protocol.demonstrations`, each with its ``check_*``). The body model's groups
(``experiment.mae``, ``experiment.ctrl``), shared with the sweep and the task experiments, are
in :mod:`mjx_musc.runners.body_models`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import jax
import numpy as np

from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.model import mae, scenarios
from mjx_musc.model.body_model import BodyModel, CtrlSolveConfig, check_ctrl_solve
from mjx_musc.protocol import compensation, demonstrations, learned, limiter_check, oracle, teaching
from mjx_musc.protocol.setup import load_checkpoint, muscle_mask
from mjx_musc.report import plotting, sanity
from mjx_musc.report.figures import (demonstrations_figure, deviation_figure, e_bars_figure,
                                     error_series_figure, oracle_figure, teaching_figure)
from mjx_musc.report.ranking import identical_commands
from mjx_musc.report.render import (ComparisonVideoConfig, check_video, teaching_video,
                                    video_methods)
from mjx_musc.report.sanity import physics_reports
from mjx_musc.report.stats import mean_ci
from mjx_musc.report.tables import (LIMITER_LABELS, deviation_deg, deviation_fits, e_table,
                                    format_table, paired_table, ranking)
from mjx_musc.protocol.compensation import get_methods
from mjx_musc.protocol.demonstrations import DemonstrationsConfig, check_demonstrations
from mjx_musc.protocol.oracle import OracleConfig, check_oracle
from mjx_musc.protocol.teaching import MotionConfig, TeachingConfig, check_teaching
from mjx_musc.runners.body_models import (ComparisonMAEConfig, body_model_for, check_mae_source,
                                          trains_mae)
from mjx_musc.runners.lifecycle import Progress, RunConfigBase, check_common, start_run
from mjx_musc.runners.mae import TRAIN_STAGES
from mjx_musc.runs import RunDir
from mjx_musc.schema import check_positive
from mjx_musc.sim import rollouts, simulate
from mjx_musc.sim.body import Body, load_body
from mjx_musc.sim.params import RealismConfig, SimParams, sim_params


# --------------------------------------------------------------------------- config


@dataclasses.dataclass
class ComparisonExperimentConfig:
  """The paper's comparison experiment (§IV-B): N teachings of one motion, every method.

  Attributes:
    kind: ``comparison``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of the pushes, the load-cell noise (and the MAE's data).
    n_teachings: ``N`` random teachings (each taught with every limiter setting).
    methods: compensation methods (:data:`mjx_musc.protocol.compensation.METHODS`).
    limiter: tension-limiter settings of the teachings (``f_max`` etc. from
      ``controller.limiter``); reproductions run with the limiter off.
    body_model: ``mae`` (trained or loaded, ``mae``) or ``exact`` (the nominal analytic
      body: the method's assumptions on the model hold).
    excluded_muscles: muscles left out of the compensation (their ``Δl`` is 0).
    batch_size: rollouts per compiled call (memory bound; the batch is chunked).
    time_chunk: keyframes per rollout segment (``null``: the whole motion in one
      program); long motions then need device memory for ``time_chunk`` keyframes only.
    plot_teaching: the teaching drawn in the single-teaching figures.
    motion: the original motion.
    teaching: the pushes.
    ctrl: CTRL's tension solve.
    mae: the MAE (when ``body_model=mae``).
    oracle: the ORACLE beside the methods.
    demonstrations: the multi-demonstration stage.
    compensation: a trained compensation network: its checkpoint adds ``LEARNED``.
    video: the video of one teaching (original | teaching | methods).
  """

  kind: Literal["comparison"] = "comparison"
  name: str = "comparison"
  seed: int = 0
  n_teachings: int = 16
  methods: list[str] = dataclasses.field(default_factory=lambda: [
      "ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"])
  limiter: list[bool] = dataclasses.field(default_factory=lambda: [False, True])
  body_model: str = "mae"
  excluded_muscles: list[str] = dataclasses.field(default_factory=list)
  batch_size: int = 4096
  time_chunk: int | None = None
  plot_teaching: int = 0
  motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
  teaching: TeachingConfig = dataclasses.field(default_factory=TeachingConfig)
  ctrl: CtrlSolveConfig = dataclasses.field(default_factory=CtrlSolveConfig)
  mae: ComparisonMAEConfig = dataclasses.field(default_factory=ComparisonMAEConfig)
  oracle: OracleConfig = dataclasses.field(default_factory=OracleConfig)
  demonstrations: DemonstrationsConfig = dataclasses.field(default_factory=DemonstrationsConfig)
  compensation: learned.LearnedSourceConfig = dataclasses.field(
      default_factory=learned.LearnedSourceConfig)
  video: ComparisonVideoConfig = dataclasses.field(default_factory=ComparisonVideoConfig)


def comparison_methods(exp: ComparisonExperimentConfig) -> list[str]:
  """The methods of the run: ``experiment.methods``, with ``LEARNED`` last when
  ``experiment.compensation.checkpoint`` is set and the list does not name it."""
  names = list(exp.methods)
  if exp.compensation.checkpoint is not None and "LEARNED" not in names:
    names.append("LEARNED")
  return names


@dataclasses.dataclass
class ComparisonRunConfig(RunConfigBase):
  """Top-level config of the comparison run (``mjx-musc``, the main job)."""

  experiment: ComparisonExperimentConfig = dataclasses.field(
      default_factory=ComparisonExperimentConfig)


def validate_comparison(cfg: ComparisonRunConfig) -> ComparisonRunConfig:
  """Range checks of the comparison config that need no model; returns ``cfg``.

  The checkpoint directory must exist (``experiment.mae.checkpoint``); muscle names and
  the waypoints' length are checked against the body when it loads.

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  if int(e.n_teachings) != e.n_teachings or e.n_teachings <= 0:
    raise ConfigError(f"experiment.n_teachings must be a positive integer, got {e.n_teachings}")
  check_positive("experiment.batch_size", e.batch_size)
  if e.time_chunk is not None:
    check_positive("experiment.time_chunk", e.time_chunk)
  if not e.methods:
    raise ConfigError("experiment.methods: list at least one method")
  try:
    get_methods(e.methods)
  except ConfigError as err:
    raise ConfigError(f"experiment.methods: {err}") from None
  if not e.limiter or len(set(e.limiter)) != len(e.limiter):
    raise ConfigError(f"experiment.limiter must list distinct settings (false: off, true: on), "
                      f"got {e.limiter}")
  if not 0 <= e.plot_teaching < e.n_teachings:
    raise ConfigError(f"experiment.plot_teaching must be in [0, n_teachings), got "
                      f"{e.plot_teaching}")
  check_positive("experiment.motion.duration", e.motion.duration)
  check_teaching(e.teaching, "experiment.teaching")
  check_ctrl_solve(e.ctrl, "experiment.ctrl")
  check_oracle(e.oracle, "experiment.oracle", e.n_teachings)
  if e.oracle.enabled and e.oracle.state_dir is not None and cfg.run.dir is not None:
    state, run_dir = (pathlib.Path(x).expanduser().resolve()
                      for x in (e.oracle.state_dir, cfg.run.dir))
    if state == run_dir or run_dir in state.parents:  # a rerun empties its run directory
      raise ConfigError(f"experiment.oracle.state_dir: {e.oracle.state_dir} is inside run.dir "
                        f"({cfg.run.dir}), which a rerun empties; choose a directory outside it")
  if e.compensation.checkpoint is None and "LEARNED" in e.methods:
    raise ConfigError("experiment.methods: LEARNED needs experiment.compensation.checkpoint "
                      "(compensation/ of an experiment=learn_compensation run)")
  if e.compensation.checkpoint is not None:
    try:
      learned.read_header(e.compensation.checkpoint)
    except ConfigError as err:
      raise ConfigError(f"experiment.compensation.checkpoint: {err}") from None
    margin = e.compensation.fallback_margin
    if margin is not None and not margin >= 0:
      raise ConfigError(f"experiment.compensation.fallback_margin must be >= 0 (or null: "
                        f"never fall back), got {margin}")
  check_demonstrations(e.demonstrations, "experiment.demonstrations", e.n_teachings)
  check_mae_source(e)
  v = e.video
  check_video(v, "experiment.video")
  unknown = [m for m in v.methods or () if m not in comparison_methods(e)]
  if unknown:
    raise ConfigError(f"experiment.video.methods: {unknown} are not methods of this run "
                      f"({comparison_methods(e)})")
  if v.teaching is not None and not 0 <= v.teaching < e.n_teachings:
    raise ConfigError(f"experiment.video.teaching must be in [0, n_teachings = "
                      f"{e.n_teachings}), got {v.teaching}")
  if v.limiter is not None and v.limiter not in e.limiter:
    raise ConfigError(f"experiment.video.limiter: {v.limiter} is not one of experiment.limiter "
                      f"{list(e.limiter)}")
  return cfg


# -------------------------------------------------------------------------- the run


def nonfinite_teachings(result: teaching.TeachingResult, names: Sequence[str]
                        ) -> tuple[np.ndarray, list[dict[str, Any]]]:
  """Teachings whose rollouts hold NaN/inf, in teaching or in any method's reproduction.

  Returns:
    ``(bad, where)``: ``(L, N)`` flags and one record per bad teaching naming the
    limiter index, the teaching, whether its teaching rollout failed, and the methods
    whose reproduction did.

  Raises:
    NonFiniteRolloutError: when the original motion's own rollout is non-finite (then
      nothing can be compared).
  """
  fin = lambda x, k: np.isfinite(x.reshape(x.shape[:k] + (-1,))).all(-1)
  if not fin(result.original_theta, 1).all():
    raise NonFiniteRolloutError(np.nonzero(~fin(result.original_theta, 1))[0], ["theta"],
                                "the original motion (rows: limiter settings)")
  teach_bad = np.zeros(result.theta_rep.shape[:2], bool)
  for x in result.teaching.values():
    teach_bad |= ~fin(x, 2)
  rep_bad = ~(fin(result.theta_rep, 3) & fin(result.tension_rep, 3))  # (L, N, M)
  bad = teach_bad | rep_bad.any(-1)
  where = [{"limiter_index": int(li), "teaching": int(n), "teaching_rollout": bool(teach_bad[li, n]),
            "reproductions": [names[m] for m in np.nonzero(rep_bad[li, n])[0]]}
           for li, n in zip(*np.nonzero(bad))]
  return bad, where


@dataclasses.dataclass(frozen=True)
class Setup:
  """What a comparison (or sweep) run loads before its run directory exists.

  Attributes:
    body: the simulated body.
    params: the simulated hardware (``sim_params`` of the config).
    nominal: the robot's nominal parameters (realism off).
    mask: ``(n,)`` compensated muscles, or ``None`` for all.
    theta_ref: ``(T, n_joints)`` the original motion, rad.
    spec: static rollout settings.
    loaded: the MAE of ``experiment.mae.checkpoint``, if given.
    note: one line describing it.
    learned: the compensation network of ``experiment.compensation.checkpoint``, if given.
  """

  body: Body
  params: SimParams
  nominal: SimParams
  mask: np.ndarray | None
  theta_ref: np.ndarray
  spec: simulate.RolloutSpec
  loaded: mae.MAEModel | None
  note: str
  learned: learned.LearnedCompensation | None = None


def load_setup(cfg: ComparisonRunConfig) -> Setup:
  """Load the body, parameters, motion and (if given) the MAE checkpoint.

  Raises:
    ConfigError: for a config that does not fit the body (muscle names, waypoints,
      duration, a checkpoint of another body).
  """
  exp = cfg.experiment
  body = load_body(cfg.body)
  params = sim_params(body, cfg.controller, cfg.realism,
                      force_scale=exp.teaching.force_scale)
  nominal = sim_params(body, cfg.controller, RealismConfig(enabled=False))
  mask = muscle_mask(body, exp.excluded_muscles)
  n_kf = int(round(exp.motion.duration / cfg.controller.keyframe_period))
  if n_kf < 1 or abs(n_kf * cfg.controller.keyframe_period - exp.motion.duration) > 1e-6:
    raise ConfigError(f"experiment.motion.duration ({exp.motion.duration}) must be a "
                      f"multiple of controller.keyframe_period "
                      f"({cfg.controller.keyframe_period})")
  theta_ref = teaching.scripted_motion(body, exp.motion.waypoints, exp.motion.times,
                                       n_keyframes=n_kf,
                                       keyframe_period=cfg.controller.keyframe_period)
  spec = simulate.rollout_spec(body, n_kf, cfg.controller)
  loaded = load_checkpoint(exp, body)
  source = getattr(exp, "compensation", None)
  net = None
  if source is not None and source.checkpoint is not None:
    try:
      net = learned.load_learned(source.checkpoint, muscle_names=body.spec.muscle_names,
                                 joint_names=body.spec.joint_names)
    except ConfigError as err:
      raise ConfigError(f"experiment.compensation.checkpoint: {err}") from None
    net = net.replace(spec=dataclasses.replace(net.spec,
                                               fallback_margin=source.fallback_margin))
  note = (f"{cfg.body.mjcf}: {body.n_muscles} muscles, {len(body.spec.joint_names)} "
          f"joints; {n_kf} keyframes, {spec.physics_steps} physics steps per rollout"
          + (f"; MAE from {exp.mae.checkpoint}" if loaded is not None else "")
          + (f"; LEARNED from {source.checkpoint}" if net is not None else ""))
  return Setup(body=body, params=params, nominal=nominal, mask=mask, theta_ref=theta_ref,
               spec=spec, loaded=loaded, note=note, learned=net)


def teaching_pushes(exp: ComparisonExperimentConfig) -> tuple[Any, jax.Array]:
  """The ``N`` teachings' pushes and the load-cell noise key, from ``experiment.seed``.

  Teaching ``i`` is the same for every ``N`` (the keys are split per teaching).
  """
  k_push, k_noise = jax.random.split(jax.random.PRNGKey(exp.seed), 2)
  t = exp.teaching
  pushes = scenarios.sample_pushes(
      jax.random.split(k_push, exp.n_teachings), exp.motion.duration, t.max_force,
      n_pushes=t.n_pushes, duration=tuple(map(float, t.push_duration)),
      bandwidth=float(t.push_bandwidth))
  return pushes, k_noise


def comparison_stages(cfg: ComparisonRunConfig) -> list[str]:
  """The comparison's stages, in order: the MAE's when it trains one, the ORACLE's and the
  demonstrations' when enabled."""
  exp = cfg.experiment
  return (["load"] + (list(TRAIN_STAGES) if trains_mae(exp) else []) + ["teach", "table", "plot"]
          + (["video"] if exp.video.enabled else [])
          + (["oracle"] if exp.oracle.enabled else [])
          + (["demos"] if exp.demonstrations.enabled else []))


def _banner(cfg: ComparisonRunConfig, where: str) -> str:
  exp = cfg.experiment
  return (f"mjx-musc {exp.name}: {exp.n_teachings} teachings × {len(exp.limiter)} limiter "
          f"setting(s) × {len(comparison_methods(exp))} methods, {exp.motion.duration:g} s motion, "
          f"body model {exp.body_model}, on {where}")


class LimiterCheck:
  """The limiter against the body (:func:`mjx_musc.protocol.limiter_check.limiter_engagement`):
  with the limiter on, an original motion whose CTRL tensions exceed ``f_max`` (checked
  before any rollout) or whose unpushed rollout builds up a limiter state (checked after)
  stops the run with a :class:`ConfigError` naming ``controller.limiter.f_max`` and a value
  that would not engage (``run.physics_check=fail``), or is warned about, recorded in
  ``metrics.json`` (``limiter_check``) and marks every limiter-on row (``warn``)."""

  def __init__(self, limiter: Sequence[bool], f_max: np.ndarray, muscle_names: Sequence[str],
               *, fail: bool, say: Callable[[str], None], save: Callable[[], Any]) -> None:
    self.on = [i for i, x in enumerate(limiter) if x]
    self.f_max, self.names, self.fail, self.say, self.save = f_max, muscle_names, fail, say, save
    self.report: dict[str, Any] = {}
    self.engaged, self.message = False, ""

  def _judge(self, report: dict[str, Any]) -> None:
    self.report = report
    if not report["engaged"] or self.engaged:
      return
    self.engaged = True
    self.message = limiter_check.limiter_engagement_message(report, going_on=not self.fail)
    if self.fail:
      self.save()
      raise ConfigError(self.message)
    self.say(f"      WARNING: {self.message}")

  def before_rollouts(self, original: teaching.Original) -> None:
    if self.on:
      self._judge(limiter_check.limiter_engagement(original.f_ref, self.f_max,
                                              muscle_names=self.names))

  def after_rollouts(self, result: teaching.TeachingResult) -> None:
    if self.on:
      dle = np.asarray(result.original_sensed["delta_l_e"])[self.on]
      self._judge(limiter_check.limiter_engagement(result.original.f_ref, self.f_max, dle,
                                              muscle_names=self.names))


def run_comparison(cfg: ComparisonRunConfig | Mapping[str, Any], *,
                   overrides: Sequence[str] | None = None, verbose: bool = True
                   ) -> pathlib.Path:
  """Run the comparison experiment (module docstring) and write a complete run directory.

  Args:
    cfg: a :class:`ComparisonRunConfig`, or a dict / composed Hydra config.
    overrides: the command-line overrides, recorded in ``overrides.yaml``.
    verbose: print progress and the ``E`` table.

  Returns:
    The run directory (holding ``COMPLETE``; with ``run.resume=true``, the same run
    found complete there, skipped).

  Raises:
    ConfigError: bad config (before any directory is made) or unusable ``run.dir``.
    NonFiniteRolloutError: every teaching of a limiter setting non-finite (the run
      directory is marked ``FAILED``).
  """
  started = start_run(cfg, schema=ComparisonRunConfig, validate=validate_comparison,
                      stages=comparison_stages, banner=_banner, overrides=overrides,
                      verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started  # run.resume=true and this run is complete already
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment
  methods = compensation.get_methods(comparison_methods(exp))
  names = [m.name for m in methods]
  limiter = [bool(x) for x in exp.limiter]
  with progress.stage("load", "loading body, parameters and the original motion") as st:
    setup = load_setup(cfg)
    body, params, nominal, spec = setup.body, setup.params, setup.nominal, setup.spec
    st.note = setup.note

  metrics: dict[str, Any] = {"experiment": exp.name, "backend": started.platform,
                             "device": started.device, "rollout_backend": backend}
  with started.run_dir() as run:
    model = body_model_for(run, started, setup, metrics)
    if setup.learned is not None:
      metrics["compensation"] = _learned_record(exp.compensation.checkpoint, model, metrics,
                                                progress)

    n_roll = len(limiter) * (1 + exp.n_teachings * (1 + len(methods)))
    with progress.stage("teach", f"original, {exp.n_teachings * len(limiter)} teachings "
                        f"and their reproductions ({n_roll} rollouts of "
                        f"{exp.motion.duration:g} s)") as st:
      pushes, k_noise = teaching_pushes(exp)
      check = LimiterCheck(limiter, np.asarray(params.limiter.f_max), body.spec.muscle_names,
                           fail=cfg.run.physics_check == "fail", say=progress.say,
                           save=lambda: run.write_json("metrics.json", metrics))
      result = teaching.teach_and_reproduce(
          body, params, nominal, model, setup.theta_ref, pushes, methods,
          limiter_enabled=limiter, key=k_noise, spec=spec, chunk=exp.batch_size,
          muscle_mask=setup.mask, time_chunk=exp.time_chunk, say=progress.say,
          backend=backend, learned=setup.learned, check_original=check.before_rollouts)
      check.after_rollouts(result)
      if check.report:
        metrics["limiter_check"] = check.report
      steps = n_roll * spec.physics_steps
      run_s = result.seconds["teaching"] + result.seconds["reproduction"]
      metrics["teaching"] = {"seconds": result.seconds, "rollouts": n_roll,
                             "physics_steps": steps,
                             # compiles included
                             "physics_steps_per_s": steps / max(run_s, 1e-9)}
      st.note = ", ".join(f"{k} {v:.1f} s" for k, v in result.seconds.items())
      sanity.record_sanity(physics_reports(
          body, original_tension=result.original_tension, original_theta=result.original_theta,
          theta_ref=result.original.theta_ref, teaching_tension=result.teaching["tension"],
          original_path_length=result.original_path_length,
          teaching_theta=result.teaching["theta"],
          teaching_path_length=result.teaching["tendon_length"], f_ref=result.original.f_ref),
                           metrics=metrics, say=progress.say,
                           mjcf=cfg.body.mjcf, fail=cfg.run.physics_check == "fail",
                           save=lambda m: run.write_json("metrics.json", m))

    with progress.stage("table", "E table, per-teaching E, arrays") as st:
      bad, excluded = nonfinite_teachings(result, names)
      valid = ~bad
      if setup.learned is not None:  # over the teachings the table counts
        metrics["compensation"]["fallback"] = fallback = learned.fallback_report(
            setup.learned, result.learned_fallback, [LIMITER_LABELS[on] for on in limiter],
            valid)
        progress.say(f"      {fallback['message']}")
      for rec in excluded:
        rec["limiter"] = LIMITER_LABELS[limiter[rec.pop("limiter_index")]]
      if excluded:
        progress.say(f"      WARNING: {len(excluded)} teaching(s) with NaN/inf left out of "
                     f"every method's statistics: {excluded[:10]}")
      for li in range(len(limiter)):
        if not valid[li].any():
          raise NonFiniteRolloutError(np.nonzero(bad[li])[0], ["theta"],
                                      f"every teaching with the limiter "
                                      f"{LIMITER_LABELS[limiter[li]]}")
      rows = e_table(result.error.E, names, limiter, valid,
                     identical=identical_commands(methods, result.terms, valid))
      if check.engaged:  # run.physics_check=warn: every limiter-on row says so
        for r in rows:
          r["limiter_engaged_in_original"] = r["limiter"] == LIMITER_LABELS[True]
      run.write_csv("E_table.csv", rows)
      run.write_text("E_table.md", format_table(rows, markdown=True) + (
          f"\nLimiter-on rows: **{check.message}**\n" if check.engaged else "") + (
          f"\n{metrics['compensation']['fallback']['message']}\n"
          if setup.learned is not None else ""))
      paired = paired_table(result.error.E, names, limiter, valid)
      if paired:
        run.write_csv("E_paired.csv", paired)
      dev = deviation_deg(result.teaching["theta"], result.original_theta)  # (L, N)
      run.write_csv("E_per_teaching.csv", _per_teaching_rows(result, body, names, limiter,
                                                             valid, dev))
      _save_arrays(run, result, body, names, limiter, valid)
      metrics["table"] = rows
      metrics["paired_vs_ALL"] = paired
      metrics["ranking"] = {LIMITER_LABELS[on]: ranking(rows, LIMITER_LABELS[on])
                            for on in limiter}
      metrics["deviation_fit"] = fits = deviation_fits(result.error.E, dev, names, limiter,
                                                       valid)
      metrics["excluded_teachings"] = excluded
      metrics["diagnostics"] = _diagnostics(result, names, limiter, valid)
      st.note = ("E_table.csv, E_table.md, E_paired.csv, E_per_teaching.csv, teaching.npz, "
                 "reproduction.npz")

    with progress.stage("plot", "figures") as st:
      _figures(run, result, body, names, limiter, rows, exp.plot_teaching,
               cfg.controller.keyframe_period, valid)
      plotting.save_figure(deviation_figure(result.error.E, dev, names, limiter, valid, fits),
                           run.file("E_vs_deviation.png"))
      st.note = ("error_series_teaching.png, error_series_mean.png, E_bars.png, "
                 "teaching_joint_angles.png, E_vs_deviation.png")

    if exp.video.enabled:
      v = exp.video
      k = exp.plot_teaching if v.teaching is None else v.teaching
      li = len(limiter) - 1 if v.limiter is None else limiter.index(bool(v.limiter))
      with progress.stage("video", f"rendering teaching {k} (limiter "
                          f"{LIMITER_LABELS[limiter[li]]}): original | teaching | "
                          f"{' | '.join(video_methods(v, names))}") as st:
        metrics["video"] = teaching_video(run.file("video"), v, body, result, names,
                                          limiter_index=li, teaching=k,
                                          keyframe_period=cfg.controller.keyframe_period)
        st.note = metrics["video"]["message"]

    if exp.oracle.enabled:
      with progress.stage("oracle", f"ORACLE on {exp.oracle.n_teachings} teaching(s) per "
                          f"limiter setting ({exp.oracle.steps} gradient steps)") as st:
        metrics["oracle"] = _oracle_stage(run, cfg, setup, model, result, pushes, methods,
                                          k_noise, valid, progress)
        st.note = "oracle_table.csv, oracle_paired.csv, oracle.npz, oracle.png"

    if exp.demonstrations.enabled:
      d = exp.demonstrations
      with progress.stage("demos", f"{d.n_corrections} corrections × {max(d.counts)} "
                          f"demonstrations, combined D = {list(d.counts)}") as st:
        metrics["demonstrations"] = _demonstrations_stage(run, cfg, setup, model, result,
                                                          pushes, k_noise, progress)
        st.note = ("demonstrations.csv, demonstrations_paired.csv, demonstrations.npz, "
                   "demonstrations.png")

    started.write_metrics(run, metrics)

  if verbose:
    print()
    print(f"E = mean over keyframes of ||θ_data − θ_rep||₂ over joints (deg); "
          f"{exp.n_teachings} teachings, 95 % CI (Student t); ratios of the means with "
          f"paired bootstrap 95 % CIs:")
    print(format_table(rows), end="")
    for on in limiter:
      label = LIMITER_LABELS[on]
      print(f"limiter {label}: {metrics['ranking'][label]}")
    if setup.learned is not None:
      print(metrics["compensation"]["fallback"]["message"])
    print(f"done in {metrics['total_s']:.1f} s: {run.path}")
  return run.path


def _learned_record(checkpoint: str, model: BodyModel, metrics: dict[str, Any],
                    progress: Progress) -> dict[str, Any]:
  """What the run's LEARNED was trained on (its checkpoint's ``trained_on``), and a warning
  when that was another body model than this run's (by content): its features are this
  model's terms."""
  trained_on = learned.read_header(checkpoint).get("trained_on", {})
  here, there = learned.body_model_fingerprint(model), trained_on.get("body_model_fingerprint")
  if there is None:  # a checkpoint from before fingerprints: compare the MAE's paths
    a, b = metrics.get("mae", {}).get("checkpoint"), trained_on.get("mae_checkpoint")
    same = (a is not None and b is not None and pathlib.Path(a).expanduser().resolve()
            == pathlib.Path(b).expanduser().resolve())
  else:
    same = here == there
  if not same:
    progress.say(f"      WARNING: LEARNED was trained with another body model "
                 f"({trained_on.get('body_model')}, {trained_on.get('mae_checkpoint')}) than "
                 f"this run's: its features are this model's terms")
  return {"checkpoint": str(checkpoint), "trained_on": trained_on, "same_body_model": same,
          "body_model_fingerprint": here}


def _per_teaching_rows(result: teaching.TeachingResult, body: Body, names: Sequence[str],
                       limiter: Sequence[bool], valid: np.ndarray, dev: np.ndarray
                       ) -> list[dict[str, Any]]:
  """Rows of ``E_per_teaching.csv``; ``dev``: ``(L, N)`` the teachings' ``D``, deg
  (:func:`deviation_deg`), as ``deviation_deg`` and, for older notebooks, under its first
  name ``teaching_deviation_deg``."""
  push = np.linalg.norm(result.teaching["external_force"], axis=-1).max(-1)  # (L, N)
  joints = body.spec.joint_names
  rows = []
  for li, on in enumerate(limiter):
    for n in range(valid.shape[1]):
      for mi, name in enumerate(names):
        row = {"limiter": LIMITER_LABELS[bool(on)], "teaching": n, "method": name,
               "E_deg": float(result.error.E[li, n, mi]), "finite": bool(valid[li, n]),
               "max_push_n": float(push[li, n]), "deviation_deg": float(dev[li, n]),
               "teaching_deviation_deg": float(dev[li, n])}
        row.update({f"E_{j}_deg": float(result.error.per_joint[li, n, mi, k])
                    for k, j in enumerate(joints)})
        rows.append(row)
  return rows


def _save_arrays(run: RunDir, result: teaching.TeachingResult, body: Body,
                 names: Sequence[str], limiter: Sequence[bool], valid: np.ndarray) -> None:
  o = result.original
  run.save_npz("teaching.npz", {
      "theta_ref": o.theta_ref, "l_ref": o.l_ref, "f_ref": o.f_ref,
      "original_theta": result.original_theta,
      "limiter_enabled": result.limiter_enabled,
      **{f"teaching_{k}": v for k, v in result.teaching.items()},
      "delta_l_h": result.terms.delta_l_h, "delta_l_s": result.terms.delta_l_s,
      "theta_est": result.terms.theta_est,
      "joint_names": np.asarray(body.spec.joint_names),
      "muscle_names": np.asarray(body.spec.muscle_names)})
  run.save_npz("reproduction.npz", {
      "methods": np.asarray(names), "limiter_enabled": result.limiter_enabled,
      "valid": valid, "theta_rep": result.theta_rep, "E": result.error.E,
      "E_per_joint": result.error.per_joint, "E_series": result.error.series})


def _diagnostics(result: teaching.TeachingResult, names: Sequence[str],
                 limiter: Sequence[bool], valid: np.ndarray) -> dict[str, Any]:
  """How far teaching pushed the arm, and the paper's assumption (i): tensions in
  reproduction vs ``f_ref`` (per method)."""
  out: dict[str, Any] = {}
  f_ref = result.original.f_ref
  for li, on in enumerate(limiter):
    keep = valid[li]
    th = result.teaching["theta"][li, keep]
    dev = np.rad2deg(np.linalg.norm(th - result.original_theta[li][None], axis=-1))
    ten = result.teaching["tension"][li, keep]
    f_rep = result.tension_rep[li, keep]  # (n, M, T, muscles)
    out[LIMITER_LABELS[bool(on)]] = {
        "teaching_deviation_mean_deg": float(dev.mean()),
        "teaching_deviation_max_deg": float(dev.max()),
        "teaching_max_tension_n": float(ten.max()),
        "teaching_slack_fraction": float(np.mean(ten < 1.0)),
        "max_delta_l_e_mm": float(1e3 * result.teaching["delta_l_e"][li, keep].max()),
        "original_vs_theta_ref_deg": float(np.rad2deg(np.linalg.norm(
            result.original_theta[li] - result.original.theta_ref, axis=-1)).mean()),
        "reproduction_tension_minus_f_ref_mean_abs_n": {
            name: float(np.abs(f_rep[:, mi] - f_ref[None]).mean())
            for mi, name in enumerate(names)},
        "teaching_tension_minus_f_ref_mean_abs_n": float(np.abs(ten - f_ref[None]).mean()),
    }
  return out


def _figures(run: RunDir, result: teaching.TeachingResult, body: Body, names: Sequence[str],
             limiter: Sequence[bool], rows: Sequence[Mapping[str, Any]], k: int, period: float,
             valid: np.ndarray) -> None:
  series = result.error.series  # (L, N, M, T)
  plotting.save_figure(error_series_figure(
      series[:, k], names, limiter, period, band=False,
      title=f"|θ_data − θ_rep| per method, teaching {k}"),
      run.file("error_series_teaching.png"))
  # The teachings of the table: per limiter setting, the finite ones.
  per_limiter = [series[li, valid[li]] for li in range(len(limiter))]
  counts = "/".join(str(int(v.sum())) for v in valid)
  plotting.save_figure(error_series_figure(
      per_limiter, names, limiter, period, band=True,
      title=f"|θ_data − θ_rep| per method, mean and 25–75 % band over {counts} teachings"),
      run.file("error_series_mean.png"))
  plotting.save_figure(e_bars_figure(rows, names, limiter, counts), run.file("E_bars.png"))
  li = len(limiter) - 1
  show = {n: result.theta_rep[li, k, names.index(n)] for n in ("ALL", "NONE", "THETA")
          if n in names}
  plotting.save_figure(teaching_figure(
      result.original.theta_ref, result.original_theta[li], result.teaching["theta"][li, k],
      show, body.spec.joint_names, period,
      f"teaching {k}, limiter {LIMITER_LABELS[limiter[li]]}"),
      run.file("teaching_joint_angles.png"))


def oracle_state_path(cfg: ComparisonRunConfig) -> pathlib.Path | None:
  """Where this run's ORACLE descent saves its state (``experiment.oracle.state_dir``):
  ``oracle_<digest>.npz``, the digest of the run's config without its ``run`` section and
  the ``state_dir`` itself, so a rerun of the same run (``run.resume=true``, another
  ``run.dir``) resumes it and another run's descent never is; ``None`` when unset."""
  o = cfg.experiment.oracle
  if o.state_dir is None:
    return None
  data = dataclasses.asdict(cfg)
  data.pop("run", None)
  data["experiment"]["oracle"].pop("state_dir")
  digest = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
  return pathlib.Path(o.state_dir).expanduser() / f"oracle_{digest[:16]}.npz"


def _oracle_stage(run: RunDir, cfg: ComparisonRunConfig, setup: Setup,
                  model: BodyModel, result: teaching.TeachingResult, pushes: Any,
                  methods: Sequence[compensation.Method], key: jax.Array, valid: np.ndarray,
                  progress: Progress) -> dict[str, Any]:
  """The ORACLE beside the methods on the first ``K`` teachings: tables, arrays, figure."""
  exp = cfg.experiment
  o = exp.oracle
  names = [m.name for m in methods]
  limiter = [bool(x) for x in exp.limiter]
  res = oracle.oracle_reproduction(
      setup.body, setup.params, result, pushes, methods, model=model, nominal=setup.nominal,
      key=key, spec=setup.spec, n_teachings=o.n_teachings,
      settings=oracle.OracleSettings(steps=o.steps, learning_rate_mm=o.learning_rate_mm),
      chunk=o.batch_size, rollout_chunk=exp.batch_size, time_chunk=exp.time_chunk,
      muscle_mask=setup.mask, say=progress.say, backend=rollouts.resolve_backend(cfg.backend),
      learned=setup.learned, state_path=oracle_state_path(cfg))
  k = o.n_teachings
  E = np.concatenate([result.error.E[:, :k], res.error.E[..., None]], axis=-1)  # (L, K, M+1)
  ok = valid[:, :k] & np.isfinite(res.error.E)
  if not ok.all():
    progress.say(f"      WARNING: {int((~ok).sum())} ORACLE teaching(s) non-finite, left out")
  all_names = names + ["ORACLE"]
  rows = e_table(E, all_names, limiter, ok, empty_ok=True)
  paired = paired_table(E, all_names, limiter, ok, reference="ORACLE")
  run.write_csv("oracle_table.csv", rows)
  run.write_csv("oracle_paired.csv", paired)
  run.save_npz("oracle.npz", {
      "methods": np.asarray(names), "limiter_enabled": result.limiter_enabled,
      "valid": ok, "delta_l": res.delta_l, "delta_l_start": res.delta_l_start,
      "start_method": res.start_method,
      "kept_start": res.kept_start, "theta_rep": res.theta_rep, "E": res.error.E, "E_series": res.error.series,
      "E_methods": result.error.E[:, :k], "loss": res.loss})
  plotting.save_figure(oracle_figure(rows, res.loss, all_names, limiter, ok),
                       run.file("oracle.png"))
  best = {}
  for on in limiter:
    block = {r["method"]: r["mean_deg"] for r in rows if r["limiter"] == LIMITER_LABELS[on]}
    best_name = min(names, key=lambda n: block[n])
    best[LIMITER_LABELS[on]] = {
        "best_method": best_name, "best_method_mean_deg": block[best_name],
        "oracle_mean_deg": block["ORACLE"],
        "oracle_share_of_ALL": (block["ORACLE"] / block["ALL"] if "ALL" in block
                                else float("nan"))}
  for label, b in best.items():
    progress.say(f"      limiter {label}: ORACLE {b['oracle_mean_deg']:.3f} deg vs best method "
                 f"{b['best_method']} {b['best_method_mean_deg']:.3f} deg")
  return {"n_teachings": k, "steps": o.steps, "learning_rate_mm": o.learning_rate_mm,
          "kept_start": int(res.kept_start.sum()), "seconds": res.seconds, "table": rows, "paired_vs_ORACLE": paired, "summary": best}


def _demonstrations_stage(run: RunDir, cfg: ComparisonRunConfig, setup: Setup,
                          model: BodyModel, result: teaching.TeachingResult,
                          pushes: Any, key: jax.Array, progress: Progress) -> dict[str, Any]:
  """E against the number of combined demonstrations: tables, arrays, figure."""
  exp = cfg.experiment
  d = exp.demonstrations
  methods = compensation.get_methods(d.methods)
  names = [m.name for m in methods]
  res = demonstrations.teach_demonstrations(
      setup.body, setup.params, setup.nominal, model, result.original,
      jax.tree.map(lambda x: x[:d.n_corrections], pushes), methods, counts=d.counts,
      limiter=d.limiter, key=jax.random.fold_in(key, 1), spec=setup.spec,
      force_jitter=d.force_jitter, direction_jitter_deg=d.direction_jitter_deg,
      timing_jitter=d.timing_jitter, chunk=exp.batch_size, muscle_mask=setup.mask,
      say=progress.say, backend=rollouts.resolve_backend(cfg.backend))
  E = res.error.E  # (Q, C, M)
  ok = np.isfinite(E).all(axis=(0, 2))  # (C,): a correction counts in every D or none
  if not ok.any():
    raise NonFiniteRolloutError(np.arange(E.shape[1]), ["theta"], "every correction's "
                                "multi-demonstration reproduction")
  if not ok.all():
    progress.say(f"      WARNING: corrections {np.nonzero(~ok)[0].tolist()} non-finite, "
                 "left out")
  rows, paired = [], []
  for qi, n_d in enumerate(res.counts):
    for mi, name in enumerate(names):
      m, sd, lo, hi = mean_ci(E[qi, ok, mi])
      rows.append({"demonstrations": int(n_d), "method": name, "n": int(ok.sum()),
                   "mean_deg": m, "std_deg": sd, "ci95_low_deg": lo, "ci95_high_deg": hi})
      if qi:
        dm, _, dlo, dhi = mean_ci(E[qi, ok, mi] - E[0, ok, mi])
        paired.append({"demonstrations": int(n_d), "method": name,
                       "reference_demonstrations": int(res.counts[0]), "n": int(ok.sum()),
                       "mean_diff_deg": dm, "ci95_low_deg": dlo, "ci95_high_deg": dhi})
  run.write_csv("demonstrations.csv", rows)
  run.write_csv("demonstrations_paired.csv", paired)
  run.save_npz("demonstrations.npz", {
      "counts": res.counts, "methods": np.asarray(names), "valid": ok,
      "theta_target": res.theta_target, "theta_demo": res.theta_demo,
      "demo_deviation": res.demo_deviation, "theta_rep": res.theta_rep, "E": E,
      "E_series": res.error.series})
  plotting.save_figure(demonstrations_figure(rows, names, res.demo_deviation[ok]),
                       run.file("demonstrations.png"))
  dev = res.demo_deviation[ok]
  progress.say("      " + "; ".join(
      f"{r['method']} D={r['demonstrations']}: {r['mean_deg']:.3f}" for r in rows))
  return {"n_corrections": int(d.n_corrections), "counts": [int(c) for c in res.counts],
          "limiter": d.limiter, "seconds": res.seconds, "table": rows, "paired_vs_first": paired,
          "demonstration_deviation_mean_deg": float(dev.mean()),
          "excluded_corrections": np.nonzero(~ok)[0].tolist()}


