"""``mjx-musc experiment=learn_compensation``: train LEARNED, the compensation network.

Stages, each printed with its wall time:

1. load the body, the simulated hardware and the original motion (as the comparison);
2. the robot's body model (``experiment.mae``: trained in the run, or loaded — use the
   MAE of the comparison runs the network is for, ``experiment.mae.checkpoint``);
3. teach: the training teachings (``experiment.seed``, ``n_teachings`` per limiter
   setting and condition) and the validation teachings (``validation_seed``,
   ``n_validation``), each with its original and the base methods' reproductions (their
   ``E`` are the curves' references). ``experiment.conditions`` makes the training a
   mixture: every combination of its values (the sweep's traced axes, e.g. force scale ×
   K × tendon friction) is a condition with teachings of its own (push seed ``seed +``
   :data:`CONDITION_SEED_STRIDE` ``· c`` for condition ``c``), all in one data set whose
   feature statistics (``feature_scale``, ``feature_range``) are the mixture's;
4. learn (:func:`mjx_musc.protocol.learned_training.train_learned`): end to end through the
   differentiable reproduction, one line per epoch;
5. save: ``compensation/`` (orbax checkpoint: what ``experiment.compensation.checkpoint``
   of a comparison loads), ``training_curve.csv`` and ``training_curve.png``, and
   ``metrics.json``.

The comparison's default teachings (``experiment.seed=0``) are not among the training
teachings by default (``seed: 1``, ``validation_seed: 2``), so a comparison run with the
checkpoint evaluates the network on teachings it never saw.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.model.body_model import CtrlSolveConfig, check_ctrl_solve
from mjx_musc.protocol import compensation, learned, learned_training, teaching
from mjx_musc.protocol.learned import LearnedNetworkConfig, check_network
from mjx_musc.protocol.learned_training import LearnedTrainingConfig, check_training
from mjx_musc.protocol.teaching import MotionConfig, TeachingConfig, check_teaching
from mjx_musc.report import plotting
from mjx_musc.report.figures import learning_curve_figure
from mjx_musc.runners import comparison, sweep
from mjx_musc.runners.body_models import (ComparisonMAEConfig, body_model_for, body_model_label,
                                          check_mae_source, trains_mae)
from mjx_musc.runners.lifecycle import RunConfigBase, check_common, start_run
from mjx_musc.runners.mae import TRAIN_STAGES
from mjx_musc.schema import check_positive

#: The methods reproduced beside the teachings: the curves' references (and the bases).
REFERENCE_METHODS = ("ALL", "ALL-O", "NONE")
#: Condition ``c`` of a training mixture draws its pushes from seed ``seed + c · stride``
#: (condition 0 is the run's own seed; the comparison's seed 0 is never drawn).
CONDITION_SEED_STRIDE = 1000


@dataclasses.dataclass
class LearnCompensationExperimentConfig:
  """Training the compensation network LEARNED on simulated teachings.

  Attributes:
    kind: ``learn_compensation``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of the training teachings (and of an MAE trained in the run).
    n_teachings: training teachings per limiter setting and condition.
    validation_seed: PRNG seed of the validation teachings.
    n_validation: validation teachings per limiter setting and condition (0: the best
      epoch is chosen on the training teachings, reproduced by the methods' program).
    conditions: the training mixture: a nested mapping of the sweep's traced axes
      (:data:`mjx_musc.runners.sweep.SWEEP_AXES`) to values, every combination one
      condition, e.g. ``{experiment: {teaching: {force_scale: [0, 1]}}, controller:
      {stiffness: [5e4, 1e4]}}``; ``null`` (or empty): the run's own settings only.
    limiter: tension-limiter settings of the teachings.
    body_model: ``mae`` or ``exact``.
    excluded_muscles: muscles left out of the compensation.
    batch_size: rollouts per compiled call of the teachings and validations.
    time_chunk: keyframes per rollout segment (``null``: whole motion).
    motion: the original motion.
    teaching: the pushes.
    ctrl: CTRL's tension solve.
    mae: the MAE.
    network: the compensation network.
    training: its training.
  """

  kind: Literal["learn_compensation"] = "learn_compensation"
  name: str = "learn_compensation"
  seed: int = 1
  n_teachings: int = 16
  validation_seed: int = 2
  n_validation: int = 4
  conditions: dict[str, Any] | None = None
  limiter: list[bool] = dataclasses.field(default_factory=lambda: [False, True])
  body_model: str = "mae"
  excluded_muscles: list[str] = dataclasses.field(default_factory=list)
  batch_size: int = 4096
  time_chunk: int | None = None
  motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
  teaching: TeachingConfig = dataclasses.field(default_factory=TeachingConfig)
  ctrl: CtrlSolveConfig = dataclasses.field(default_factory=CtrlSolveConfig)
  mae: ComparisonMAEConfig = dataclasses.field(default_factory=ComparisonMAEConfig)
  network: LearnedNetworkConfig = dataclasses.field(default_factory=LearnedNetworkConfig)
  training: LearnedTrainingConfig = dataclasses.field(default_factory=LearnedTrainingConfig)


@dataclasses.dataclass
class LearnCompensationRunConfig(RunConfigBase):
  """Top-level config of ``experiment=learn_compensation``."""

  experiment: LearnCompensationExperimentConfig = dataclasses.field(
      default_factory=LearnCompensationExperimentConfig)


def validate_learn_compensation(cfg: LearnCompensationRunConfig) -> LearnCompensationRunConfig:
  """Range checks that need no model; returns ``cfg``.

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  if int(e.n_teachings) != e.n_teachings or e.n_teachings < 1:
    raise ConfigError(f"experiment.n_teachings must be a positive integer, got {e.n_teachings}")
  if int(e.n_validation) != e.n_validation or e.n_validation < 0:
    raise ConfigError(f"experiment.n_validation must be an integer >= 0, got {e.n_validation}")
  if not 0 <= e.validation_seed < 2**32:
    raise ConfigError(f"experiment.validation_seed must be in [0, 2**32), got "
                      f"{e.validation_seed}")
  if e.n_validation and e.validation_seed == e.seed:
    raise ConfigError("experiment.validation_seed must differ from experiment.seed (the "
                      "validation teachings would be the training teachings)")
  if not e.limiter or len(set(e.limiter)) != len(e.limiter):
    raise ConfigError(f"experiment.limiter must list distinct settings, got {e.limiter}")
  check_positive("experiment.batch_size", e.batch_size)
  if e.time_chunk is not None:
    check_positive("experiment.time_chunk", e.time_chunk)
  check_positive("experiment.motion.duration", e.motion.duration)
  check_teaching(e.teaching, "experiment.teaching")
  check_ctrl_solve(e.ctrl, "experiment.ctrl")
  check_network(e.network, "experiment.network")
  check_training(e.training, "experiment.training")
  if e.training.init_from is not None:
    _check_init_from(e.training.init_from, e.network)
  check_mae_source(e)
  sweep.sweep_axes(e.conditions or {}, "experiment.conditions")
  return cfg


def training_conditions(exp: LearnCompensationExperimentConfig) -> list[dict[str, float]]:
  """The mixture's conditions ``{dotted key: value}`` (``[{}]``: the run's own)."""
  axes = sweep.sweep_axes(exp.conditions or {}, "experiment.conditions")
  return sweep.sweep_points(axes, grid=True) if axes else [{}]


def learn_stages(cfg: LearnCompensationRunConfig) -> list[str]:
  """The stages, in order (the MAE's when it trains one)."""
  return (["load"] + (list(TRAIN_STAGES) if trains_mae(cfg.experiment) else [])
          + ["teach", "learn", "save"])


def _banner(cfg: LearnCompensationRunConfig, where: str) -> str:
  e = cfg.experiment
  n_cond = len(training_conditions(e))
  per = f" × {n_cond} conditions" if n_cond > 1 else ""
  return (f"mjx-musc {e.name}: LEARNED on {e.n_teachings} × {len(e.limiter)}{per} training "
          f"and {e.n_validation} × {len(e.limiter)}{per} validation teachings, "
          f"{e.motion.duration:g} s motion, {e.training.epochs} epochs, on {where}")


def run_learn_compensation(cfg: LearnCompensationRunConfig | Mapping[str, Any], *,
                           overrides: Sequence[str] | None = None, verbose: bool = True
                           ) -> pathlib.Path:
  """Train LEARNED (module docstring) and write a complete run directory.

  Returns:
    The run directory (``compensation/`` is the checkpoint).

  Raises:
    ConfigError: bad config (before any directory is made).
  """
  started = start_run(cfg, schema=LearnCompensationRunConfig,
                      validate=validate_learn_compensation, stages=learn_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment
  methods = compensation.get_methods(REFERENCE_METHODS)
  names = [m.name for m in methods]
  limiter = [bool(x) for x in exp.limiter]
  conditions = training_conditions(exp)
  with progress.stage("load", "loading body, parameters and the original motion") as st:
    setup = comparison.load_setup(cfg)
    hw, nominal = sweep.point_params(setup.body, cfg, conditions)
    st.note = setup.note + (f"; {len(conditions)} training conditions"
                            if len(conditions) > 1 else "")

  metrics: dict[str, Any] = {"experiment": exp.name, "backend": started.platform,
                             "device": started.device, "rollout_backend": backend}
  with started.run_dir() as run:
    model = body_model_for(run, started, setup, metrics)
    sets: dict[str, learned_training.TeachingSet] = {}
    per_condition: list[dict[str, Any]] = []
    with progress.stage("teach", f"{exp.n_teachings} training and {exp.n_validation} "
                        f"validation teachings × {len(limiter)} limiter setting(s)"
                        + (f" × {len(conditions)} conditions" if len(conditions) > 1 else "")
                        ) as st:
      for which, seed, n in (("train", exp.seed, exp.n_teachings),
                             ("validation", exp.validation_seed, exp.n_validation)):
        if not n:
          continue
        parts = []
        for c, values in enumerate(conditions):
          row = jax.tree.map(lambda x: x[c], (hw, nominal))
          part = dataclasses.replace(exp, seed=seed + CONDITION_SEED_STRIDE * c, n_teachings=n)
          data, where = _teachings(setup, model, row, part, methods, names, limiter,
                                   backend, progress.say, f"{which} {values or ''}".strip())
          metrics.setdefault("excluded_teachings", {}).setdefault(which, []).extend(
              [{**w, "condition": c} for w in where])
          per_condition.append({"set": which, "condition": c, **values, "seed": part.seed,
                                "rows": data.size,
                                **learned_training.method_columns(names, data)})
          parts.append(data)
        sets[which] = learned_training.concatenate(parts)
      refs = {w: learned_training.method_columns(names, s) for w, s in sets.items()}
      metrics["teachings"] = {w: {"rows": s.size, **refs[w]} for w, s in sets.items()}
      metrics["conditions"] = per_condition
      st.note = "; ".join(f"{w}: " + ", ".join(f"{k[2:-4]} {v:.3f}" for k, v in r.items())
                          for w, r in refs.items())

    with progress.stage("learn", f"{exp.training.epochs} epochs of "
                        f"{sets['train'].size // min(exp.training.batch_size, sets['train'].size)}"
                        " gradient steps through the reproduction") as st:
      x_train = learned.features(sets["train"].terms, sets["train"].terms_orig,
                                 sets["train"].theta_ref)
      lc = learned.init_learned(exp.network, muscle_names=setup.body.spec.muscle_names,
                                joint_names=setup.body.spec.joint_names,
                                feature_scale=learned.feature_spread(x_train),
                                feature_range=learned.feature_range(x_train))
      if exp.training.init_from is not None:
        lc = _continued(exp.training.init_from, lc)
      res = learned_training.train_learned(
          setup.body, lc, sets["train"], sets.get("validation"), exp.training,
          spec=setup.spec, mask=setup.mask, chunk=exp.batch_size, time_chunk=exp.time_chunk,
          backend=backend, say=progress.say)
      st.note = (f"best epoch {res.best_epoch}: validation E "
                 f"{res.history[res.best_epoch]['val_E_deg']:.3f} deg; "
                 f"{res.seconds['steps'] / max(res.steps, 1):.1f} s per gradient step")

    with progress.stage("save", "checkpoint, training curve") as st:
      val_refs = refs.get("validation", refs["train"])
      curve = [{**row, **{f"val_{k}": v for k, v in val_refs.items()}} for row in res.history]
      run.write_csv("training_curve.csv", curve)
      run.write_csv("training_conditions.csv", per_condition)
      plotting.save_figure(learning_curve_figure(res.history, val_refs, res.best_epoch),
                           run.file("training_curve.png"))
      trained_on = {"body_model": body_model_label(exp), "mjcf": cfg.body.mjcf,
                    "mae_checkpoint": metrics.get("mae", {}).get("checkpoint"),
                    "body_model_fingerprint": learned.body_model_fingerprint(model),
                    "seed": exp.seed, "n_teachings": exp.n_teachings,
                    "conditions": conditions, "init_from": exp.training.init_from,
                    "validation_seed": exp.validation_seed, "n_validation": exp.n_validation,
                    "limiter": limiter, "motion_duration": exp.motion.duration,
                    "best_epoch": res.best_epoch,
                    "best_val_E_deg": res.history[res.best_epoch]["val_E_deg"]}
      learned.save_learned(run.file("compensation"), res.learned, trained_on=trained_on)
      metrics["training"] = {
          "epochs": exp.training.epochs, "steps": res.steps, "best_epoch": res.best_epoch,
          "seconds": res.seconds,
          "seconds_per_step": res.seconds["steps"] / max(res.steps, 1),
          "teachings_per_step": min(exp.training.batch_size, sets["train"].size),
          "history": res.history, "trained_on": trained_on}
      st.note = "compensation/, training_curve.csv, training_conditions.csv, training_curve.png"
    started.write_metrics(run, metrics)

  if verbose:
    best = res.history[res.best_epoch]
    print(f"LEARNED: validation E {best['val_E_deg']:.3f} deg (epoch {res.best_epoch}) vs "
          + ", ".join(f"{k[2:-4]} {v:.3f}" for k, v in val_refs.items())
          + f"; checkpoint {run.file('compensation')}")
    print(f"done in {metrics['total_s']:.1f} s: {run.path}")
  return run.path


#: The network's saved spec fields that ``experiment.network`` sets (``init_from`` must match).
_NETWORK_FIELDS = ("hidden_sizes", "window", "base", "output_scale_mm", "bound_fraction",
                   "bound_floor_mm")


def _check_same_network(path: str, saved: Mapping[str, Any], want: Mapping[str, Any]) -> None:
  """``saved`` (a checkpoint's spec) against ``want`` on :data:`_NETWORK_FIELDS`, naming
  ``experiment.training.init_from`` and the first field that differs."""
  for name in _NETWORK_FIELDS:
    if saved.get(name) != want[name]:
      raise ConfigError(f"experiment.training.init_from: {path} is a network with "
                        f"{name}={saved.get(name)}, experiment.network gives {want[name]}")


def _check_init_from(path: str, network: LearnedNetworkConfig) -> None:
  """Before any compute: the checkpoint's network is ``experiment.network``'s (its header)."""
  try:
    spec = learned.read_header(path).get("spec", {})
  except ConfigError as e:
    raise ConfigError(f"experiment.training.init_from: {e}") from None
  want = {n: list(v) if isinstance(v := getattr(network, n), (list, tuple)) else v
          for n in _NETWORK_FIELDS}
  _check_same_network(path, spec, want)


def _continued(path: str, fresh: learned.LearnedCompensation) -> learned.LearnedCompensation:
  """The network of ``path`` (``experiment.training.init_from``) to go on training: its
  weights and feature scale, its features' training range widened to ``fresh``'s (this
  run's training teachings); its spec must be ``fresh``'s (``experiment.network``)."""
  try:
    lc = learned.load_learned(path, muscle_names=fresh.spec.muscle_names,
                              joint_names=fresh.spec.joint_names)
  except ConfigError as e:
    raise ConfigError(f"experiment.training.init_from: {e}") from None
  _check_same_network(path, lc.spec.to_dict(), fresh.spec.to_dict())
  if not lc.spec.has_ranges:  # a checkpoint without ranges (∓inf): this run's
    return lc.replace(feature_lo=fresh.feature_lo, feature_hi=fresh.feature_hi,
                      spec=dataclasses.replace(lc.spec, has_ranges=fresh.spec.has_ranges))
  return lc.replace(feature_lo=jnp.minimum(lc.feature_lo, fresh.feature_lo),
                    feature_hi=jnp.maximum(lc.feature_hi, fresh.feature_hi))


def _teachings(setup: comparison.Setup, model: Any, hw_nominal: tuple[Any, Any],
               part: LearnCompensationExperimentConfig, methods: Sequence[Any],
               names: Sequence[str], limiter: Sequence[bool], backend: str,
               say: Any, label: str) -> tuple[learned_training.TeachingSet, list[dict]]:
  """One condition's teachings (``part``'s seed and count, its simulated hardware and
  nominal constants) as a :class:`~mjx_musc.protocol.learned_training.TeachingSet`, the
  non-finite ones left out (returned, with where)."""
  params, nominal = hw_nominal
  pushes, key = comparison.teaching_pushes(part)
  result = teaching.teach_and_reproduce(
      setup.body, params, nominal, model, setup.theta_ref, pushes, methods,
      limiter_enabled=list(limiter), key=key, spec=setup.spec, chunk=part.batch_size,
      muscle_mask=setup.mask, time_chunk=part.time_chunk, say=say, backend=backend)
  data = learned_training.teaching_set(result, params, pushes, key, model=model,
                                       nominal=nominal)
  bad, where = comparison.nonfinite_teachings(result, names)
  if bad.all():
    raise NonFiniteRolloutError(np.arange(bad.size), ["theta"], f"every {label} teaching")
  if bad.any():  # reported, and left out: never learnt from or averaged in
    say(f"      WARNING: {len(where)} {label} teaching(s) with NaN/inf left out: "
        f"{where[:10]}")
    data = data.select(np.nonzero(~bad.ravel())[0])
  return data, where
