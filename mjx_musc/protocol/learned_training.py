"""Training LEARNED (:mod:`mjx_musc.protocol.learned`) end to end through the reproduction.

The loss is the methods' own measure, computed through the differentiable MJX
reproduction of each training teaching (the ORACLE's machinery,
:func:`mjx_musc.protocol.oracle.reproduction_theta`: keyframes rematerialised, non-finite
cotangents zeroed at keyframe boundaries):

    L(φ) = mean_b  E_b(φ),   E_b(φ) = mean_t ‖θ_data,b,t − θ_rep,b,t(l_ref + Δl_φ(x_b))‖₂,

with ``x_b`` what the robot measured in teaching ``b`` (never ``θ_data``, which only the
loss sees) and the same load-cell noise draws as the methods' reproductions. Minibatches
of ``batch_size`` teachings, AdamW (``learning_rate`` cosine-decayed to
``final_learning_rate_fraction`` of it, ``weight_decay``), gradients clipped to
``grad_clip`` per teaching (each row's gradient on its own; rows whose gradient is
non-finite or overflows are left out of their step, counted).

Why end to end rather than regression on ORACLE ``Δl`` targets (docs/design.md §5): an
ORACLE target costs its descent's steps (each a forward and backward reproduction) per
teaching before any training, so one target costs what ``steps`` epochs of end-to-end
training cost, and the ORACLE's ``Δl`` is not unique (15 muscles for 5 joints: the
co-contraction directions leave ``E`` unchanged), so a regression would fit arbitrary
choices along them; end to end the network is judged by ``E`` alone.

After every epoch the network's commands are reproduced by the methods' rollout program
(the run's backend) on the validation teachings; the epoch with the lowest validation
``E`` is kept (epoch 0, the untrained network, is its base method, so the kept network is
never worse than its base on those teachings).
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from mjx_musc import batching
from mjx_musc.errors import ConfigError
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, learned as learned_lib, oracle, teaching
from mjx_musc.schema import check_nonneg, check_positive
from mjx_musc.sim import rollouts, simulate
from mjx_musc.sim.body import Body
from mjx_musc.sim.params import SimParams

Array = jax.Array


@dataclasses.dataclass
class LearnedTrainingConfig:
  """Training of the compensation network (``experiment.training``).

  Attributes:
    epochs: passes over the training teachings.
    batch_size: teachings per gradient step (each a forward and a backward reproduction).
    learning_rate: AdamW's peak step size.
    final_learning_rate_fraction: the cosine decay's end, as a fraction of it.
    weight_decay: AdamW's decoupled weight decay.
    grad_clip: norm clip of each teaching's gradient (per row, before the mean).
    seed: the minibatches' order.
    init_from: ``compensation/`` of an earlier run to go on training from (its weights
      and feature scale; the network config must match it, and its features' training
      range is widened to this run's); ``None``: a fresh network.
  """

  epochs: int = 8
  batch_size: int = 8
  learning_rate: float = 1e-3
  final_learning_rate_fraction: float = 0.1
  weight_decay: float = 1e-4
  grad_clip: float = 0.1
  seed: int = 0
  init_from: str | None = None


def check_training(t: LearnedTrainingConfig, where: str) -> None:
  """Range checks (``<where>.<field>``)."""
  for name in ("epochs", "batch_size"):
    v = getattr(t, name)
    if int(v) != v or v < 1:
      raise ConfigError(f"{where}.{name} must be an integer >= 1, got {v}")
  check_positive(f"{where}.learning_rate", t.learning_rate)
  check_nonneg(f"{where}.weight_decay", t.weight_decay)
  check_positive(f"{where}.grad_clip", t.grad_clip)
  if not 0 < t.final_learning_rate_fraction <= 1:
    raise ConfigError(f"{where}.final_learning_rate_fraction must be in (0, 1], got "
                      f"{t.final_learning_rate_fraction}")
  if t.init_from is not None and not pathlib.Path(t.init_from).expanduser().is_dir():
    raise ConfigError(f"{where}.init_from: {t.init_from} is not a directory (a "
                      "compensation/ checkpoint of an experiment=learn_compensation run)")


@struct.dataclass
class TeachingSet:
  """Teachings to learn from or validate on, one row per (limiter setting, teaching).

  Attributes:
    params: ``(B, ...)`` the reproductions' simulated hardware (limiter off).
    scenarios: ``(B, ...)`` the reproductions, commanding ``l_ref``.
    theta_data: ``(B, T, n_joints)`` the teachings' hidden joint angles, rad (the loss only).
    terms: the paper's terms, ``(B, T, ...)``.
    terms_orig: the terms relative to the measured unpushed original, ``(B, T, ...)``.
    E_methods: ``(B, M)`` the run's methods' ``E`` on these teachings, degrees.
    theta_ref: ``(T, n_joints)`` the original motion's targets, rad.
  """

  params: SimParams
  scenarios: simulate.Scenario
  theta_data: np.ndarray
  terms: compensation.CompensationTerms
  terms_orig: compensation.CompensationTerms
  E_methods: np.ndarray
  theta_ref: np.ndarray

  @property
  def size(self) -> int:
    return int(np.shape(self.theta_data)[0])

  def select(self, idx: np.ndarray) -> TeachingSet:
    """The rows ``idx`` only."""
    take = lambda x: np.asarray(x)[idx]
    return self.replace(params=jax.tree.map(take, self.params),
                        scenarios=jax.tree.map(take, self.scenarios),
                        theta_data=take(self.theta_data), terms=jax.tree.map(take, self.terms),
                        terms_orig=jax.tree.map(take, self.terms_orig),
                        E_methods=take(self.E_methods))


def concatenate(sets: Sequence[TeachingSet]) -> TeachingSet:
  """One set of every row of ``sets`` (a training mixture's conditions, in order); they
  share the original motion's targets ``theta_ref``."""
  if len(sets) == 1:
    return sets[0]
  for s in sets[1:]:
    if not np.array_equal(s.theta_ref, sets[0].theta_ref):
      raise ValueError("teaching sets of different original motions cannot be concatenated")
  cat = lambda *xs: np.concatenate([np.asarray(x) for x in xs])
  return sets[0].replace(
      params=jax.tree.map(cat, *[s.params for s in sets]),
      scenarios=jax.tree.map(cat, *[s.scenarios for s in sets]),
      theta_data=cat(*[s.theta_data for s in sets]),
      terms=jax.tree.map(cat, *[s.terms for s in sets]),
      terms_orig=jax.tree.map(cat, *[s.terms_orig for s in sets]),
      E_methods=cat(*[s.E_methods for s in sets]))


def teaching_set(result: teaching.TeachingResult, params: SimParams, pushes: Any, key: Array,
                 *, model: BodyModel, nominal: SimParams) -> TeachingSet:
  """The :class:`TeachingSet` of every teaching of a :func:`~mjx_musc.protocol.teaching.teach_and_reproduce`
  run (its ``params``, ``pushes``, noise ``key``; its body model and nominal constants
  give the ``-O`` terms)."""
  n_lim, n_teach = np.shape(result.theta_rep)[:2]
  rows = n_lim * n_teach
  flat = lambda x: np.asarray(x).reshape((rows,) + np.shape(x)[2:])
  row_params, row_scen = teaching.replay_rows(result.original, params, pushes, n_lim, n_teach,
                                              key)
  terms_orig = teaching.measured_original_terms(model, nominal, result)
  return TeachingSet(
      params=row_params, scenarios=row_scen, theta_data=flat(result.teaching["theta"]),
      terms=jax.tree.map(flat, result.terms), terms_orig=jax.device_get(terms_orig),
      E_methods=flat(result.error.E), theta_ref=np.asarray(result.original.theta_ref))


@dataclasses.dataclass(frozen=True)
class _Hyper:
  """Static optimiser settings (hashed by ``jit``)."""

  learning_rate: float
  final_fraction: float
  weight_decay: float
  grad_clip: float
  total_steps: int


def _optimizer(h: _Hyper) -> optax.GradientTransformation:
  # No clip here: the step's gradient is a mean of rows each clipped to grad_clip
  # (_train_step), so its norm never exceeds it.
  lr = optax.cosine_decay_schedule(h.learning_rate, max(h.total_steps, 1), alpha=h.final_fraction)
  return optax.adamw(lr, weight_decay=h.weight_decay)


def rows(tree: Any, idx: np.ndarray) -> Any:
  """The rows ``idx`` of every leaf of ``tree``."""
  return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)[idx]), tree)


@functools.partial(jax.jit, static_argnames=("spec", "hyper"))
def _train_step(lc: learned_lib.LearnedCompensation, opt_state: Any, model, data0,
                params: SimParams, scen: simulate.Scenario, theta_data: Array,
                terms: compensation.CompensationTerms,
                terms_orig: compensation.CompensationTerms, theta_ref: Array, mask: Array,
                spec: simulate.RolloutSpec, hyper: _Hyper):
  """One step: every row's gradient on its own, clipped to ``grad_clip`` (per-row
  clipping), the rows whose ``E`` or gradient is non-finite — or overflows float32, as a
  reproduction through a stiff stretch of friction or the limiter's switch can — left out
  (counted), the rest averaged. A global clip of the batch's mean let one such row turn
  every step into a zero update (measured on the mixture of conditions, 2026-12-22)."""
  def one(p, pp, sc, th, tm, to):
    first = lambda t: jax.tree.map(lambda x: x[None], t)
    dl = learned_lib.delta_l(lc.replace(params=p), first(tm), first(to), theta_ref)[0] * mask
    # MJX's backward pass gives a NaN cotangent at isolated steps (oracle module doc): zeroed
    # per (keyframe, muscle) of Δl here, or one bad entry would poison every weight.
    dl = oracle.finite_cotangent(dl)
    rep = oracle.reproduction_theta(model, data0, pp, sc.replace(commands=sc.commands + dl),
                                    spec)
    return oracle.smooth_error(th, rep)

  e, g = jax.vmap(jax.value_and_grad(one), in_axes=(None, 0, 0, 0, 0, 0))(
      lc.params, params, scen, theta_data, terms, terms_orig)  # (b,), leaves (b, ...)
  rows_sq = sum(jnp.sum(jnp.where(jnp.isfinite(x), x, jnp.inf).reshape(x.shape[0], -1) ** 2, 1)
                for x in jax.tree.leaves(g))
  norm = jnp.sqrt(rows_sq)  # (b,): inf where a row's gradient is non-finite or overflows
  ok = jnp.isfinite(e) & jnp.isfinite(norm)
  scale = jnp.where(ok, jnp.minimum(1.0, hyper.grad_clip / jnp.maximum(norm, 1e-30)), 0.0)
  n_ok = jnp.maximum(jnp.sum(ok), 1)

  def mean_rows(x):
    keep = ok.reshape((-1,) + (1,) * (x.ndim - 1))
    return jnp.sum(jnp.where(keep, x, 0.0) * scale.reshape(keep.shape), 0) / n_ok

  g = jax.tree.map(mean_rows, g)
  updates, opt_state = _optimizer(hyper).update(g, opt_state, lc.params)
  new = lc.replace(params=optax.apply_updates(lc.params, updates))
  median_norm = jnp.nanmedian(jnp.where(ok, norm, jnp.nan))
  return new, opt_state, jnp.rad2deg(e), median_norm, jnp.sum(~ok)


def reproduce(body: Body, lc: learned_lib.LearnedCompensation, data: TeachingSet, *,
              spec: simulate.RolloutSpec, mask: np.ndarray, chunk: int,
              time_chunk: int | None, backend: str) -> np.ndarray:
  """LEARNED's ``E`` ``(B,)`` (degrees) on ``data``, reproduced by the methods' rollout
  program."""
  dl = np.asarray(teaching.learned_delta_l(lc, data.terms, data.terms_orig, data.theta_ref))
  cmd = np.asarray(data.scenarios.commands) + dl * mask
  out = rollouts.batch_rollout_chunks(
      body, data.params, data.scenarios.replace(commands=jnp.asarray(cmd)), spec,
      chunk=min(chunk, data.size), time_chunk=time_chunk, keep=teaching.TEACHING_SIGNALS,
      outputs=("theta",), backend=backend)
  return np.asarray(compensation.reproduction_error(data.theta_data, out["theta"]).E)


@dataclasses.dataclass
class TrainingResult:
  """What :func:`train_learned` returns.

  Attributes:
    learned: the network of the best epoch.
    history: one row per epoch (0: untrained): ``train_loss_deg`` (mean ``E`` of the
      epoch's minibatches before their updates, through the differentiated program),
      ``val_E_deg`` (the methods' rollout program, after the epoch), ``grad_norm`` (the
      epoch's mean of each step's median per-row gradient norm, before the per-row clip),
      ``nonfinite_gradients`` (minibatch rows whose gradient was non-finite or overflowed
      float32: left out of their step),
      ``nonfinite_training_rows`` (minibatch rows whose reproduction was non-finite: left
      out of the loss), ``nonfinite_validation_rows`` (left out of ``val_E_deg``, named),
      ``seconds``.
    best_epoch: the epoch kept.
    seconds: ``{"steps": …, "validation": …}`` wall time.
    steps: gradient steps taken.
  """

  learned: learned_lib.LearnedCompensation
  history: list[dict[str, float]]
  best_epoch: int
  seconds: dict[str, float]
  steps: int


def train_learned(body: Body, lc: learned_lib.LearnedCompensation, train: TeachingSet,
                  validation: TeachingSet | None, config: LearnedTrainingConfig, *,
                  spec: simulate.RolloutSpec, mask: np.ndarray | None = None,
                  chunk: int = 4096, time_chunk: int | None = None, backend: str = "mjx",
                  say: Callable[[str], None] | None = None) -> TrainingResult:
  """Train ``lc`` on ``train`` (module docstring), keeping the epoch best on ``validation``
  (on ``train``'s reproductions by the methods' program when there is no validation set).

  Args:
    body: the simulated body (the teachings' ground truth).
    lc: the starting network (:func:`mjx_musc.protocol.learned.init_learned`).
    train, validation: teaching sets (:func:`teaching_set`).
    config: the training settings.
    spec: rollout settings of the teachings.
    mask: ``(n,)`` the compensated muscles (``None``: all); ``Δl`` of the others is 0.
    chunk, time_chunk, backend: the validation rollouts' (the run's).
    say: progress printer.

  Raises:
    ConfigError: a bad ``config``.
  """
  check_training(config, "training")
  say = say or (lambda _: None)
  n = len(lc.spec.muscle_names)
  mask = np.ones((n,), np.float32) if mask is None else np.asarray(mask, np.float32)
  bs = min(int(config.batch_size), train.size)
  per_epoch = train.size // bs
  hyper = _Hyper(learning_rate=float(config.learning_rate),
                 final_fraction=float(config.final_learning_rate_fraction),
                 weight_decay=float(config.weight_decay), grad_clip=float(config.grad_clip),
                 total_steps=per_epoch * int(config.epochs))
  data0 = simulate.initial_data(body)
  model = batching.uncommitted(body.mjx_model)
  val = validation if validation is not None and validation.size else train

  def evaluate(net: learned_lib.LearnedCompensation, epoch: int) -> tuple[float, list[int]]:
    """Mean validation E over the finite rows, and the non-finite rows (named, never
    averaged in)."""
    e = reproduce(body, net, val, spec=spec, mask=mask, chunk=chunk, time_chunk=time_chunk,
                  backend=backend)
    bad = np.nonzero(~np.isfinite(e))[0].tolist()
    if bad:
      say(f"      WARNING: epoch {epoch}: validation rows {bad} non-finite, left out")
    return (float(e[np.isfinite(e)].mean()) if len(bad) < e.size else float("nan")), bad
  rng = np.random.default_rng(config.seed)
  # Committed to the device from the start, as the step's outputs are: one compiled step,
  # not two (an uncommitted argument lowers another module of the same program).
  lc, opt_state = jax.device_put((lc, _optimizer(hyper).init(lc.params)), jax.devices()[0])
  t_val = time.perf_counter()
  e0, bad0 = evaluate(lc, 0)
  t_val = time.perf_counter() - t_val
  history = [{"epoch": 0, "train_loss_deg": float("nan"), "val_E_deg": e0,
              "grad_norm": float("nan"), "nonfinite_gradients": 0, "nonfinite_training_rows": 0,
              "nonfinite_validation_rows": bad0, "seconds": t_val}]
  best, best_epoch, best_e = lc, 0, e0
  start = (f"untrained, = {lc.spec.base}" if config.init_from is None
           else f"the network of {config.init_from}")
  say(f"      epoch 0 ({start}): validation E {e0:.3f} deg")
  t_steps, steps = 0.0, 0
  for epoch in range(1, int(config.epochs) + 1):
    t0 = time.perf_counter()
    order = rng.permutation(train.size)
    losses, norms, bad = [], [], 0
    for b in range(per_epoch):
      idx = order[b * bs:(b + 1) * bs]
      lc, opt_state, e, gnorm, dropped = _train_step(
          lc, opt_state, model, data0, rows(train.params, idx), rows(train.scenarios, idx),
          jnp.asarray(train.theta_data[idx]), rows(train.terms, idx),
          rows(train.terms_orig, idx), jnp.asarray(train.theta_ref, jnp.float32),
          jnp.asarray(mask), spec=spec, hyper=hyper)
      losses.append(np.asarray(e))
      norms.append(float(gnorm))
      bad += int(dropped)
      steps += 1
    t_step = time.perf_counter() - t0
    t_steps += t_step
    t1 = time.perf_counter()
    e_val, bad_val = evaluate(lc, epoch)
    t_val += time.perf_counter() - t1
    e_train = np.concatenate(losses)
    finite = np.isfinite(e_train)  # non-finite rows are left out of the loss (counted)
    loss = float(e_train[finite].mean()) if finite.any() else float("nan")
    history.append({"epoch": epoch, "train_loss_deg": loss, "val_E_deg": e_val,
                    "grad_norm": float(np.mean(norms)), "nonfinite_gradients": bad,
                    "nonfinite_training_rows": int((~finite).sum()),
                    "nonfinite_validation_rows": bad_val, "seconds": time.perf_counter() - t0})
    if e_val < best_e:
      best, best_epoch, best_e = lc, epoch, e_val
    say(f"      epoch {epoch}/{config.epochs}: train E {loss:.3f} deg, validation E "
        f"{e_val:.3f} deg, |g| {np.mean(norms):.3g}, {t_step:.1f} s"
        + (f", {bad} row gradient(s) non-finite or overflowing, left out" if bad else ""))
  return TrainingResult(learned=best, history=history, best_epoch=best_epoch,
                        seconds={"steps": t_steps, "validation": t_val}, steps=steps)


def method_columns(names: Sequence[str], data: TeachingSet) -> dict[str, float]:
  """``{"E_<method>_deg": mean}`` of the run's methods on ``data`` (the curves' references)."""
  return {f"E_{n}_deg": float(np.nanmean(data.E_methods[:, i])) for i, n in enumerate(names)}
