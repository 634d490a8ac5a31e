"""Training of the MAE (:mod:`mjx_musc.model.mae`): :func:`train` and :func:`online_update`.

Training (:func:`train`) draws a mask per sample from ``MAEConfig.masks`` (default the
paper's three relations plus full autoencoding) and minimises, per sample,

    loss = Σ_{k ∈ {θ, f, l}} w_k · mean_features (ẑ_k − z_k)²,
    w_k = 1 if modality k is masked (predicted), given_weight if it is given,

i.e. every output is trained (an autoencoder), the predicted ones weighted fully; each
modality's error is a mean over its features, so the 5 joint angles weigh as much as
the 15 lengths. Adam(W) with warm-up + cosine decay; one jitted ``lax.scan`` per epoch.
:func:`online_update` continues training on new samples mixed with replayed old ones;
:func:`fit_elastic_correction` instead keeps the network and fits a change of the elastic
elements, ``a(f)`` of :mod:`mjx_musc.model.elastic`, to the new samples (the online update
of ``online.method=elastic``; docs/mae.md says why).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_musc import batching
from mjx_musc.errors import ConfigError
from mjx_musc.schema import check_positive
from mjx_musc.model import mae
from mjx_musc.model.datasets import Dataset
from mjx_musc.model.elastic import fit_elastic_correction as fit_elastic
from mjx_musc.model.mae import (MAEConfig, MAEModel, fit_normalizer, init_model,
                                mask_name)


#: The online updates of the MAE experiment: ``elastic`` fits ``a(f)`` with the network
#: fixed (:func:`fit_elastic_correction`), ``full`` keeps training the network on the new
#: samples with replay (:func:`online_update`).
ONLINE_METHODS = ("elastic", "full")


@dataclasses.dataclass
class MAEOnlineConfig:
  """Online update after the arm changes (``experiment.online`` of ``experiment=mae``).

  Two changes of the simulated arm, each measured before and after the update: every
  elastic element loses ``elastic_degradation`` of its stiffness, and (unless
  ``fault_muscle`` is null) one muscle's element alone loses ``fault_softening`` (a
  single-muscle fault, as after a rupture and repair). The robot gathers
  ``n_scenarios`` rollouts of the changed arm: half update the MAE (the first ``n`` of
  them for each ``n`` of ``curve``), half test it.

  Attributes:
    enabled: run this stage.
    methods: online updates, the first one the headline (:data:`ONLINE_METHODS`); the
      others are measured beside it at the largest amount of data.
    elastic_degradation: stiffness loss of every element in the first change.
    fault_muscle: the muscle of the single-muscle fault (``null``: that change is left out).
    fault_softening: its element's stiffness loss.
    n_scenarios: rollouts of each changed arm (half update, half test).
    n_keyframes: keyframes per rollout.
    curve: numbers of update rollouts of the curve (each ≤ ``n_scenarios // 2``).
    knot_spacing: ``elastic``: tension between the knots of ``a(f)``, N.
    smoothness: ``elastic``: weight of ``a``'s second differences.
    steps: ``full``: gradient steps.
    replay_fraction: ``full``: share of each minibatch replayed from the original training
      rollouts (learning rate ``network.online_learning_rate``).
  """

  enabled: bool = True
  methods: list[str] = dataclasses.field(default_factory=lambda: ["elastic", "full"])
  elastic_degradation: float = 0.8
  fault_muscle: str | None = "biceps"
  fault_softening: float = 0.4
  n_scenarios: int = 96
  n_keyframes: int = 50
  curve: list[int] = dataclasses.field(default_factory=lambda: [8, 16, 32, 48])
  knot_spacing: float = 10.0
  smoothness: float = 1e-2
  steps: int = 1500
  replay_fraction: float = 0.5


def check_online(o: MAEOnlineConfig, where: str) -> None:
  """Range checks of the online update (when enabled; ``where``: its dotted key). The
  fault muscle's name is checked when the body loads."""
  if not o.enabled:
    return
  if not o.methods or any(m not in ONLINE_METHODS for m in o.methods) or len(
      set(o.methods)) != len(o.methods):
    raise ConfigError(f"{where}.methods must list distinct methods of "
                      f"{list(ONLINE_METHODS)}, got {o.methods}")
  for key in ("elastic_degradation", "fault_softening"):
    if not 0 < getattr(o, key) < 1:
      raise ConfigError(f"{where}.{key} must be in (0, 1), got {getattr(o, key)}")
  for key in ("n_scenarios", "n_keyframes", "steps", "knot_spacing"):
    check_positive(f"{where}.{key}", getattr(o, key))
  if o.n_scenarios < 2:
    raise ConfigError(f"{where}.n_scenarios must be >= 2 (update and test halves), got "
                      f"{o.n_scenarios}")
  if (not o.curve or any(int(c) != c or not 1 <= c <= o.n_scenarios // 2 for c in o.curve)
      or list(o.curve) != sorted(set(o.curve))):
    raise ConfigError(f"{where}.curve must be increasing integers in [1, n_scenarios // 2 = "
                      f"{o.n_scenarios // 2}], got {o.curve}")
  if o.smoothness < 0:
    raise ConfigError(f"{where}.smoothness must be >= 0, got {o.smoothness}")
  if not 0 <= o.replay_fraction < 1:
    raise ConfigError(f"{where}.replay_fraction must be in [0, 1), got {o.replay_fraction}")


Array = jax.Array


# ---------------------------------------------------------------------------- training


def _normalized_arrays(model: MAEModel, ds: Dataset) -> Array:
  """``(N, n_joints + 2n [+ 2nk + n])``: ``[z_θ, z_f, z_l]`` and the rates and directions
  ``z_c`` of an MAE that reads them (:func:`~mjx_musc.model.mae.reads_context`)."""
  nz, cfg = model.normalizer, model.config
  zt, zf, zl = nz.normalize(jnp.asarray(ds.theta), jnp.asarray(ds.f), jnp.asarray(ds.l))
  parts = [zt, zf, zl]
  if mae.reads_context(cfg):
    parts.append(mae.context_z(mae.dataset_context(ds, cfg.history, cfg.direction_memory),
                               nz.context_scale))
  return jnp.concatenate(parts, axis=-1).astype(jnp.float32)


def _loss_terms(params: Any, cfg: MAEConfig, nj: int, n: int, z: Array, mask: Array
                ) -> Array:
  """Per-sample, per-modality mean squared errors ``(B, 3)`` in normalised units."""
  zt, zf, zl = z[:, :nj], z[:, nj:nj + n], z[:, nj + n:nj + 2 * n]
  zc = z[:, nj + 2 * n:] if mae.reads_context(cfg) else None  # given, never a target
  yt, yf, yl = mae.forward_z(params, cfg, nj, n, zt, zf, zl, mask, zc)
  return jnp.stack([jnp.mean((yt - zt) ** 2, -1), jnp.mean((yf - zf) ** 2, -1),
                    jnp.mean((yl - zl) ** 2, -1)], axis=-1)


def _weighted_loss(params, cfg, nj, n, z, mask) -> Array:
  """``mean_batch Σ_k w_k mse_k`` with ``w_k = 1`` (masked) or ``given_weight`` (given)."""
  terms = _loss_terms(params, cfg, nj, n, z, mask)
  w = jnp.where(mask > 0.5, cfg.given_weight, 1.0)
  return jnp.mean(jnp.sum(w * terms, axis=-1))


def _sample_masks(key: Array, cfg: MAEConfig, batch: int) -> Array:
  masks = jnp.asarray(cfg.masks, jnp.float32)
  p = jnp.asarray(cfg.mask_probs) / sum(cfg.mask_probs)
  return masks[jax.random.choice(key, len(cfg.masks), (batch,), p=p)]


def _optimizer(cfg: MAEConfig, total_steps: int) -> optax.GradientTransformation:
  warm = min(cfg.warmup_steps, max(total_steps // 2, 0))
  schedule = optax.warmup_cosine_decay_schedule(
      init_value=0.0 if warm else cfg.learning_rate, peak_value=cfg.learning_rate,
      warmup_steps=warm, decay_steps=max(total_steps, warm + 1),
      end_value=cfg.learning_rate * cfg.final_learning_rate_fraction)
  return _with_clip(cfg, optax.adamw(schedule, weight_decay=cfg.weight_decay))


def _with_clip(cfg: MAEConfig, opt: optax.GradientTransformation) -> optax.GradientTransformation:
  return optax.chain(optax.clip_by_global_norm(cfg.grad_clip), opt) if cfg.grad_clip else opt


@functools.partial(jax.jit, static_argnames=("cfg", "nj", "n", "n_batches", "batch_size",
                                             "total_steps"))
def _train_epoch(params, opt_state, z: Array, key: Array, *, cfg: MAEConfig, nj: int, n: int,
                 n_batches: int, batch_size: int, total_steps: int):
  """One epoch: shuffle, then ``lax.scan`` over ``n_batches`` minibatches."""
  opt = _optimizer(cfg, total_steps)
  k_perm, k_mask = jax.random.split(key)
  order = jax.random.permutation(k_perm, z.shape[0])[:n_batches * batch_size]
  order = order.reshape(n_batches, batch_size)
  mask_keys = jax.random.split(k_mask, n_batches)

  def step(carry, xs):
    params, opt_state = carry
    idx, mk = xs
    loss, grads = jax.value_and_grad(_weighted_loss)(params, cfg, nj, n, z[idx],
                                                     _sample_masks(mk, cfg, batch_size))
    updates, opt_state = opt.update(grads, opt_state, params)
    return (optax.apply_updates(params, updates), opt_state), loss

  (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), (order, mask_keys))
  return params, opt_state, jnp.mean(losses)


@functools.partial(jax.jit, static_argnames=("cfg", "nj", "n"))
def _eval_masks(params, z: Array, *, cfg: MAEConfig, nj: int, n: int) -> tuple[Array, Array]:
  """For every mask of ``cfg``: the weighted loss and the per-modality MSEs ``(M, 3)``."""
  losses, terms = [], []
  for m in cfg.masks:
    mask = jnp.broadcast_to(jnp.asarray(m, jnp.float32), (z.shape[0], 3))
    t = _loss_terms(params, cfg, nj, n, z, mask)
    w = jnp.where(mask > 0.5, cfg.given_weight, 1.0)
    losses.append(jnp.mean(jnp.sum(w * t, -1)))
    terms.append(jnp.mean(t, 0))
  return jnp.stack(losses), jnp.stack(terms)


def validation_row(model: MAEModel, ds: Dataset, prefix: str = "val") -> dict[str, float]:
  """Validation losses of ``model`` on ``ds``: ``<prefix>_loss`` (mask-probability-weighted
  training loss), ``<prefix>_loss_<mask>`` per mask, and EST/``h_l``/``h_f`` errors in
  physical units (``_est_deg``, ``_h_l_mm``, ``_h_f_N``, mean absolute)."""
  cfg = model.config
  z = _normalized_arrays(model, ds)
  losses, _ = _eval_masks(model.params, z, cfg=cfg, nj=model.n_joints, n=model.n_muscles)
  losses = np.asarray(losses)
  p = np.asarray(cfg.mask_probs) / sum(cfg.mask_probs)
  row = {f"{prefix}_loss": float(np.sum(p * losses))}
  for m, v in zip(cfg.masks, losses):
    row[f"{prefix}_loss_{mask_name(m)}"] = float(v)
  err = mae.abs_errors(model, ds)
  row[f"{prefix}_est_deg"] = float(np.mean(err["theta"]) * 180.0 / np.pi)
  row[f"{prefix}_h_l_mm"] = float(np.mean(err["l"]) * 1e3)
  row[f"{prefix}_h_f_N"] = float(np.mean(err["f"]))
  return row


def train(train_ds: Dataset, val_ds: Dataset | None, cfg: MAEConfig | None = None, *,
          callback: Callable[[dict[str, float]], bool | None] | None = None,
          verbose: bool = False) -> tuple[MAEModel, list[dict[str, float]]]:
  """Fit the normaliser on ``train_ds`` and train the MAE (module docstring).

  Each epoch is one jitted ``lax.scan`` over ``⌊N/batch⌋`` shuffled minibatches, each
  sample with a random mask from ``cfg.masks``; the learning rate warms up linearly and
  decays by a cosine over all steps.

  Args:
    train_ds: training samples.
    val_ds: validation samples (or ``None``).
    cfg: hyperparameters (default :class:`MAEConfig`).
    callback: called with every epoch's history row; returning ``True`` stops training.
    verbose: print one line per epoch.

  Returns:
    ``(model, history)``; ``history`` has one row per epoch: ``epoch``, ``step``,
    ``lr``, ``train_loss`` (mean minibatch loss of the epoch), ``time_s`` and, with
    ``val_ds``, the :func:`validation_row` fields.
  """
  cfg = cfg or MAEConfig()
  if len(train_ds) == 0:
    raise ConfigError("train: empty training set")
  nj, n = train_ds.n_joints, train_ds.n_muscles
  if val_ds is not None:
    mae.check_compatible(val_ds, nj, n, "train: val_ds")
  meta = train_ds.metadata
  model = init_model(cfg, fit_normalizer(train_ds, cfg.history, cfg.direction_memory),
                     n_joints=nj, n_muscles=n,
                     joint_names=meta.get("joint_names", ()),
                     muscle_names=meta.get("muscle_names", ()))
  z = _normalized_arrays(model, train_ds)
  batch = min(cfg.batch_size, len(train_ds))
  n_batches = len(train_ds) // batch
  total = n_batches * cfg.epochs
  opt = _optimizer(cfg, total)
  params, opt_state = model.params, opt.init(model.params)
  schedule_lr = lambda s: float(optax.warmup_cosine_decay_schedule(
      0.0, cfg.learning_rate, min(cfg.warmup_steps, total // 2), max(total, 1),
      cfg.learning_rate * cfg.final_learning_rate_fraction)(s))
  key = jax.random.PRNGKey(cfg.seed + 1)
  history: list[dict[str, float]] = []
  t0 = time.perf_counter()
  for epoch in range(cfg.epochs):
    key, k = jax.random.split(key)
    params, opt_state, loss = _train_epoch(params, opt_state, z, k, cfg=cfg, nj=nj, n=n,
                                           n_batches=n_batches, batch_size=batch,
                                           total_steps=total)
    model = model.replace(params=params)
    row = {"epoch": epoch + 1, "step": (epoch + 1) * n_batches,
           "lr": schedule_lr((epoch + 1) * n_batches), "train_loss": float(loss)}
    if val_ds is not None:
      row.update(validation_row(model, val_ds))
    row["time_s"] = time.perf_counter() - t0
    history.append(row)
    if verbose:
      print("train: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                  for k, v in row.items()), flush=True)
    if callback is not None and callback(row):
      break
  return model, history


# ----------------------------------------------------------------------- online update


@functools.partial(jax.jit, static_argnames=("cfg", "nj", "n", "steps", "n_new", "n_replay",
                                             "learning_rate"))
def _online_steps(params, opt_state, z_new: Array, z_replay: Array, key: Array, *,
                  cfg: MAEConfig, nj: int, n: int, steps: int, n_new: int, n_replay: int,
                  learning_rate: float):
  opt = _with_clip(cfg, optax.adam(learning_rate))

  def step(carry, k):
    params, opt_state = carry
    k1, k2, k3 = jax.random.split(k, 3)
    parts = [z_new[jax.random.randint(k1, (n_new,), 0, z_new.shape[0])]]
    if n_replay:
      parts.append(z_replay[jax.random.randint(k2, (n_replay,), 0, z_replay.shape[0])])
    zb = jnp.concatenate(parts)
    loss, grads = jax.value_and_grad(_weighted_loss)(params, cfg, nj, n, zb,
                                                     _sample_masks(k3, cfg, n_new + n_replay))
    updates, opt_state = opt.update(grads, opt_state, params)
    return (optax.apply_updates(params, updates), opt_state), loss

  (params, opt_state), losses = jax.lax.scan(step, (params, opt_state),
                                             jax.random.split(key, steps))
  return params, opt_state, losses


def online_update(
    model: MAEModel, new_data: Dataset, replay_data: Dataset | None = None, *,
    steps: int = 500, replay_fraction: float = 0.5, learning_rate: float | None = None,
    batch_size: int | None = None, seed: int = 0, log_every: int = 100,
) -> tuple[MAEModel, list[dict[str, float]]]:
  """Continue training on newly gathered samples, mixing in replayed old ones.

  Every step draws (with replacement) ``round((1 − replay_fraction)·B)`` samples of
  ``new_data`` and the rest of ``replay_data``, each with a random training mask, and
  takes an Adam step at the constant ``learning_rate`` on the same loss as
  :func:`train`. The normaliser stays fixed (the parameters' meaning depends on it);
  the optimiser state starts fresh. Compiled once per (data sizes, steps, batch).

  Args:
    model: the MAE to update.
    new_data: the new samples (e.g. gathered with a degraded elastic element).
    replay_data: old samples replayed against forgetting (``None``: none).
    steps: gradient steps, run as ``lax.scan`` chunks of ``log_every``.
    replay_fraction: share of each minibatch from ``replay_data``.
    learning_rate: default ``model.config.online_learning_rate``.
    batch_size: default ``model.config.batch_size``.
    seed: PRNG seed of the sampling.
    log_every: steps per history row (and per compiled chunk).

  Returns:
    ``(updated model, history)``; rows have ``step`` and ``loss`` (mean over the chunk).
  """
  cfg = model.config
  nj, n = model.n_joints, model.n_muscles
  if model.elastic is not None:
    raise ConfigError("online_update: the model carries an elastic correction, which this "
                      "update of the network would ignore; update the network before "
                      "fit_elastic_correction, or refit the correction")
  mae.check_compatible(new_data, nj, n, "online_update: new_data")
  if len(new_data) == 0:
    raise ConfigError("online_update: new_data is empty")
  if not 0.0 <= replay_fraction <= 1.0:
    raise ConfigError(f"online_update: replay_fraction must be in [0, 1], got {replay_fraction}")
  if steps <= 0 or log_every <= 0:
    raise ConfigError(f"online_update: steps and log_every must be > 0, got {steps}, "
                      f"{log_every}")
  batch = int(batch_size or cfg.batch_size)
  use_replay = replay_data is not None and len(replay_data) > 0 and replay_fraction > 0
  if use_replay:
    mae.check_compatible(replay_data, nj, n, "online_update: replay_data")
  n_replay = int(round(replay_fraction * batch)) if use_replay else 0
  n_new = batch - n_replay
  if n_new == 0:  # all replay: still at least one new sample
    n_new, n_replay = 1, batch - 1
  lr = float(learning_rate or cfg.online_learning_rate)
  z_new = _normalized_arrays(model, new_data)
  z_replay = _normalized_arrays(model, replay_data) if use_replay else z_new[:1]
  opt = _with_clip(cfg, optax.adam(lr))
  params, opt_state = model.params, opt.init(model.params)
  key = jax.random.PRNGKey(seed)
  history: list[dict[str, float]] = []
  done = 0
  t0 = time.perf_counter()
  while done < steps:
    chunk = min(log_every, steps - done)
    key, k = jax.random.split(key)
    params, opt_state, losses = _online_steps(
        params, opt_state, z_new, z_replay, k, cfg=cfg, nj=nj, n=n, steps=chunk, n_new=n_new,
        n_replay=n_replay, learning_rate=lr)
    done += chunk
    history.append({"step": done, "loss": float(jnp.mean(losses)),
                    "time_s": time.perf_counter() - t0})
  return model.replace(params=params), history


def history_columns(history: Sequence[Mapping[str, float]]) -> list[str]:
  """Every key of the history rows, first-seen order (a CSV header)."""
  cols: list[str] = []
  for row in history:
    cols += [k for k in row if k not in cols]
  return cols



@jax.jit
def _h_l_rows(model: MAEModel, theta: Array, f: Array) -> Array:
  """``h_l`` of a batch, the model traced (one program for every MAE of one config)."""
  return mae.h_l(model)(theta, f)


def fit_elastic_correction(model: MAEModel, new_data: Dataset, *, knot_spacing: float = 10.0,
                           f_max: float | None = None, smoothness: float = 1e-2,
                           ridge: float = 1e-4, batch: int = 1024
                           ) -> tuple[MAEModel, dict[str, Any]]:
  """The online update of the elastic elements: ``a(f)``
  (:func:`mjx_musc.model.elastic.fit_elastic_correction`) fitted to samples of the changed
  arm on the residual of the MAE's own ``h_l``, the network unchanged.

  Replaying the old data is not needed: the network is not touched, so nothing of it is
  forgotten, and the moment arms ``∂h_l/∂θ`` stay the network's.

  Args:
    model: the MAE (a correction it carries is replaced).
    new_data: samples of the changed arm.
    knot_spacing, f_max, smoothness, ridge: of the fit.
    batch: samples per call of ``h_l`` (a fixed shape: one compiled program).

  Returns:
    ``(updated model, info)`` (``info`` as :func:`mjx_musc.model.elastic.fit_elastic_correction`).

  Raises:
    ConfigError: empty or incompatible data, bad weights.
  """
  mae.check_compatible(new_data, model.n_joints, model.n_muscles,
                       "fit_elastic_correction: new_data")
  if len(new_data) == 0:
    raise ConfigError("fit_elastic_correction: new_data is empty")
  base = model.replace(elastic=None)
  fn = lambda th, ff: _h_l_rows(base, th, ff)
  pred = batching.map_chunks(fn, np.asarray(new_data.theta, np.float32),
                             np.asarray(new_data.f, np.float32), chunk=batch, host=True)
  a, info = fit_elastic(new_data.f, np.asarray(new_data.l) - pred, knot_spacing=knot_spacing,
                        f_max=f_max, smoothness=smoothness, ridge=ridge)
  return model.replace(elastic=a), info
