"""Musculoskeletal AutoEncoder (MAE, paper §II-B; docs/design.md §4) in Flax.

One network relates joint angles ``θ``, muscle tensions ``f`` and muscle lengths ``l``.
Each modality is normalised per feature, ``z = (x − μ)/σ`` (:class:`Normalizer`, fitted
on the training data and stored with the parameters); a mask ``m = (m_θ, m_f, m_l)``
says which modalities are given. The input is

    x = [m_θ·z_θ, m_f·z_f, m_l·z_l, m]        (masked parts are exactly 0)

and the output is all three, ``(ẑ_θ, ẑ_f, ẑ_l) = m ⊙ z + MLP(x)`` (the residual
``m ⊙ z`` makes reproducing a given modality trivial, so the layers spend themselves on
the masked ones; ``MAEConfig.residual``). The derived functions of the paper are

    h_l(θ, f) = MAE(θ, f, ·; m = (1, 1, 0))_l         (CTRL's body model)
    h_θ(f, l) = MAE(·, f, l; m = (0, 1, 1))_θ         (EST: θ_est = h_θ(f, l))
    h_f(θ, l) = MAE(θ, ·, l; m = (1, 0, 1))_f

A **history MAE** (``MAEConfig.history = k > 0``, beyond the paper) also reads the
recent motion of the muscle signals: the rates over the last ``k`` keyframes,

    c_t = [Δf_t, Δl_t, Δf_{t−1}, Δl_{t−1}, …, Δf_{t−k+1}, Δl_{t−k+1}],  Δx_t = x_t − x_{t−1},

squashed as ``z_c = tanh(c / s_c)`` with ``s_c`` each rate's median magnitude over the
training rows that have one (``Normalizer.context_scale``; ``c = 0`` is a body at rest and
stays 0) and always given (what the robot measured), appended to ``x`` before ``m``.
Coulomb friction follows the *sign* of a muscle's velocity, and the data's rates are
heavy-tailed (moves to new targets and pushes: RMS 51 N and 7 mm a keyframe at 60 N of
friction); divided by their RMS instead (``c/σ``, tried first), the slow teaching motions'
signs were near 0 and the MAE trained worse than the static one (EST 0.70° against 0.37° on
its test samples, docs/mae.md).
Friction and hysteresis make the static relation depend on where the muscles came from;
the rates say so while the muscles move. A **direction memory** (``MAEConfig.direction_memory
= ε > 0``, m) keeps it after they stop: per muscle the sign of its last keyframe length change
larger than ``ε``,

    d_t,i = sign(Δl_s,i),  s = the last keyframe ≤ t with |Δl_s,i| > ε   (0 before any),

appended to the rates as given inputs (``z_d = d``). Coulomb friction holds a muscle on the
side of its friction band it came from, which ``d`` names, for as long as the posture is
held; the rates fall to 0 a keyframe after a move. EST over a recorded sequence
(:meth:`MAEBodyModel.est_sequence`, the compensation terms' ``θ_est``) reads them;
``h_l``/``h_θ``/``h_f`` called without a context (CTRL, which plans a motion nobody has
measured, and ``Δl_h``) see ``c = 0``.

They are pure JAX functions (jit/vmap/grad), so ``G = ∂h_l/∂θ`` is
``body_model.muscle_jacobian(h_l(model), θ, f)``. A masked input is replaced by 0 with
``jnp.where`` before the network sees it: the prediction never reads it (not even a
NaN there).

As the robot's body model, :class:`MAEBodyModel` (:func:`mae_body_model`) gives CTRL and
the compensation terms through these functions, the weights traced. This module also
holds the metrics (:func:`evaluate`) and checkpoints (:func:`save_mae`, :func:`load_mae`);
training and the online update are in :mod:`mjx_musc.model.mae_training`.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc import runs
from mjx_musc.model import body_model
from mjx_musc.model.elastic import ElasticCorrection
from mjx_musc.sim.body import Body
from mjx_musc.model.datasets import Dataset
# The context a history MAE or a direction memory reads: its own module, re-exported here.
from mjx_musc.model.mae_context import (DIRECTION_SCALE, context_z, dataset_context,  # noqa: F401
                                        sequence_context)
from mjx_musc.errors import ConfigError
from mjx_musc.sim.params import SimParams

Array = jax.Array
FORMAT = "mjx_musc.mae/1"
CONFIG_FILE = "mae.json"
STATE_DIR = "state"

# Masks (θ, f, l): 1 = given. The paper's relations and full autoencoding.
MASK_L_FROM_THETA_F = (1, 1, 0)   # h_l: (θ, f) → l
MASK_THETA_FROM_F_L = (0, 1, 1)   # h_θ: (f, l) → θ   (EST)
MASK_F_FROM_L_THETA = (1, 0, 1)   # h_f: (l, θ) → f
MASK_ALL = (1, 1, 1)              # autoencoding
PAPER_MASKS = (MASK_L_FROM_THETA_F, MASK_THETA_FROM_F_L, MASK_F_FROM_L_THETA, MASK_ALL)
MASK_NAMES = {MASK_L_FROM_THETA_F: "l_from_theta_f", MASK_THETA_FROM_F_L: "theta_from_f_l",
              MASK_F_FROM_L_THETA: "f_from_theta_l", MASK_ALL: "autoencode"}

ACTIVATIONS: dict[str, Callable[[Array], Array]] = {
    "swish": jax.nn.swish, "tanh": jnp.tanh, "gelu": jax.nn.gelu,
    "softplus": jax.nn.softplus, "elu": jax.nn.elu, "relu": jax.nn.relu}
ARCHITECTURE_FIELDS = ("hidden_sizes", "activation", "residual")


def mask_name(mask: Sequence[int]) -> str:
  """``l_from_theta_f`` etc. for the paper's masks, ``mask_101`` style otherwise."""
  m = tuple(int(v) for v in mask)
  return MASK_NAMES.get(m, "mask_" + "".join(map(str, m)))


# ------------------------------------------------------------------------------ config


@dataclasses.dataclass(frozen=True)
class MAEConfig:
  """Network size and training hyperparameters (hashable: a static ``jit`` argument).

  Attributes:
    hidden_sizes: widths of the hidden layers.
    activation: hidden activation (a smooth one keeps ``G = ∂h_l/∂θ`` smooth; ``relu``
      makes it piecewise constant). One of :data:`ACTIVATIONS`.
    residual: output ``m ⊙ z + MLP(x)`` instead of ``MLP(x)``.
    learning_rate: peak learning rate.
    final_learning_rate_fraction: cosine decay ends at this fraction of the peak.
    warmup_steps: linear warm-up steps.
    batch_size: minibatch size (clamped to the training set size).
    epochs: passes over the training data.
    weight_decay: AdamW decoupled weight decay (0: Adam).
    grad_clip: global gradient-norm clip (0: none).
    masks: masks ``(m_θ, m_f, m_l)`` drawn in training (1 = given).
    mask_probs: their probabilities (normalised).
    given_weight: loss weight of outputs whose input was given (masked outputs: 1).
    online_learning_rate: constant learning rate of :func:`online_update`.
    seed: initialisation and shuffling seed.
    history: ``k``, keyframes of muscle-signal rates the network also reads (module
      docstring; 0: the paper's static MAE).
    direction_memory: ``ε`` (m): the network also reads each muscle's direction of its last
      length change larger than ``ε`` per keyframe (module docstring; 0: not).
  """

  hidden_sizes: tuple[int, ...] = (256, 256, 256)
  activation: str = "swish"
  residual: bool = True
  learning_rate: float = 3e-3
  final_learning_rate_fraction: float = 0.01
  warmup_steps: int = 200
  batch_size: int = 256
  epochs: int = 60
  weight_decay: float = 0.0
  grad_clip: float = 1.0
  masks: tuple[tuple[int, int, int], ...] = PAPER_MASKS
  mask_probs: tuple[float, ...] = (0.25, 0.25, 0.25, 0.25)
  given_weight: float = 0.1
  online_learning_rate: float = 3e-4
  seed: int = 0
  history: int = 0
  direction_memory: float = 0.0

  def __post_init__(self):
    # Normalises types only (lists from YAML/JSON → tuples, hashable for jit); the range
    # checks are :func:`check_mae_config`, called by the validators and :func:`init_model`.
    object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))
    object.__setattr__(self, "masks", tuple(tuple(int(v) for v in m) for m in self.masks))
    object.__setattr__(self, "mask_probs", tuple(float(p) for p in self.mask_probs))
    for name in ("batch_size", "epochs", "warmup_steps", "seed", "history"):
      v = getattr(self, name)
      if isinstance(v, float) and v.is_integer():  # 256.0 from code: an int
        object.__setattr__(self, name, int(v))

  def to_dict(self) -> dict[str, Any]:
    d = dataclasses.asdict(self)
    d["hidden_sizes"] = list(self.hidden_sizes)
    d["masks"] = [list(m) for m in self.masks]
    d["mask_probs"] = list(self.mask_probs)
    return d

  @classmethod
  def from_dict(cls, d: Mapping[str, Any], where: str = "mae") -> MAEConfig:
    """Build from a mapping (e.g. JSON or a Hydra node); unknown keys are errors."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
      raise ConfigError(f"{where}: unknown MAE config field(s) {unknown}")
    kw = dict(d)
    if "masks" in kw:
      kw["masks"] = tuple(tuple(m) for m in kw["masks"])
    for k in ("hidden_sizes", "mask_probs"):
      if k in kw:
        kw[k] = tuple(kw[k])
    try:
      cfg = cls(**kw)
    except (TypeError, ValueError) as e:
      if isinstance(e, ConfigError):
        raise ConfigError(f"{where}: {e}") from e
      raise ConfigError(f"{where}: bad MAE config: {e}") from e
    try:
      check_mae_config(cfg)
    except ConfigError as e:  # from a file: name the file, then the field
      if where == "mae":
        raise
      raise ConfigError(f"{where}: {e}") from None
    return cfg


def check_mae_config(cfg: MAEConfig, where: str = "mae") -> None:
  """Range checks of the network and training hyperparameters; raise :class:`ConfigError`
  naming the first bad field as ``<where>.<field>`` (called by the experiments' validators,
  :meth:`MAEConfig.from_dict` and :func:`init_model`)."""
  if not cfg.hidden_sizes or any(h <= 0 for h in cfg.hidden_sizes):
    raise ConfigError(f"{where}.hidden_sizes must be positive widths, got {cfg.hidden_sizes}")
  if cfg.activation not in ACTIVATIONS:
    raise ConfigError(f"{where}.activation must be one of {sorted(ACTIVATIONS)}, got "
                      f"{cfg.activation!r}")
  for name in ("learning_rate", "online_learning_rate"):
    if not getattr(cfg, name) > 0:
      raise ConfigError(f"{where}.{name} must be > 0, got {getattr(cfg, name)}")
  for name in ("batch_size", "epochs"):
    if int(getattr(cfg, name)) != getattr(cfg, name) or getattr(cfg, name) <= 0:
      raise ConfigError(f"{where}.{name} must be a positive integer, got {getattr(cfg, name)}")
  for name in ("warmup_steps", "weight_decay", "grad_clip", "given_weight",
               "final_learning_rate_fraction"):
    if not getattr(cfg, name) >= 0:
      raise ConfigError(f"{where}.{name} must be >= 0, got {getattr(cfg, name)}")
  if not cfg.masks:
    raise ConfigError(f"{where}.masks must list at least one mask")
  for m in cfg.masks:
    if len(m) != 3 or any(v not in (0, 1) for v in m):
      raise ConfigError(f"{where}.masks: each mask is three 0/1 values (θ, f, l), got {m}")
  if len(cfg.mask_probs) != len(cfg.masks):
    raise ConfigError(f"{where}.mask_probs: {len(cfg.mask_probs)} values for "
                      f"{len(cfg.masks)} masks")
  if any(p < 0 for p in cfg.mask_probs) or sum(cfg.mask_probs) <= 0:
    raise ConfigError(f"{where}.mask_probs must be >= 0 with a positive sum, got "
                      f"{cfg.mask_probs}")
  if int(cfg.history) != cfg.history or cfg.history < 0:
    raise ConfigError(f"{where}.history must be an integer >= 0, got {cfg.history}")
  eps = cfg.direction_memory
  if isinstance(eps, bool) or not (np.isfinite(eps) and eps >= 0):
    raise ConfigError(f"{where}.direction_memory must be a finite length >= 0 (m), got {eps}")


# -------------------------------------------------------------------------- normaliser


@struct.dataclass
class Normalizer:
  """Per-feature ``z = (x − μ)/σ`` of each modality (fitted on training data); a history
  MAE's rates ``z_c = tanh(c/s_c)`` and a direction memory's ``z_d = d`` (``context_scale``,
  ``(2·n·k [+ n],)``; ``None``: a static MAE; :func:`context_z`)."""

  theta_mean: Array
  theta_std: Array
  f_mean: Array
  f_std: Array
  l_mean: Array
  l_std: Array
  context_scale: Array | None = None

  def normalize(self, theta: Array, f: Array, l: Array) -> tuple[Array, Array, Array]:
    return ((theta - self.theta_mean) / self.theta_std, (f - self.f_mean) / self.f_std,
            (l - self.l_mean) / self.l_std)

  def denormalize(self, zt: Array, zf: Array, zl: Array) -> tuple[Array, Array, Array]:
    return (zt * self.theta_std + self.theta_mean, zf * self.f_std + self.f_mean,
            zl * self.l_std + self.l_mean)


def fit_normalizer(ds: Dataset, history: int = 0, direction_memory: float = 0.0) -> Normalizer:
  """Mean and standard deviation per feature; ``σ`` floored at 1e-3 of the modality's
  mean ``σ`` (and 1e-9) so a constant feature cannot divide by zero. With ``history``,
  also the scale of the rates :func:`dataset_context`: each one's median magnitude over
  the rows where it is not 0 (floored likewise); with ``direction_memory``, the directions'
  scale ``DIRECTION_SCALE`` (``tanh(±1/s) = ±1`` in float32: ``z_d = d``)."""
  if len(ds) == 0:
    raise ConfigError("fit_normalizer: empty data set")

  def stats(x):
    x = np.asarray(x, dtype=np.float64)
    mu, sd = x.mean(axis=0), x.std(axis=0)
    sd = np.maximum(sd, max(1e-3 * float(sd.mean()), 1e-9))
    return jnp.asarray(mu, jnp.float32), jnp.asarray(sd, jnp.float32)

  (tm, ts), (fm, fs), (lm, ls) = stats(ds.theta), stats(ds.f), stats(ds.l)
  cs, scales = None, []
  if history:
    c = np.abs(dataset_context(ds, history).astype(np.float64))
    med = np.asarray([np.median(col[col > 0]) if (col > 0).any() else 0.0 for col in c.T])
    scales.append(np.maximum(med, max(1e-3 * float(med.mean()), 1e-9)))
  if direction_memory:
    scales.append(np.full(ds.n_muscles, DIRECTION_SCALE))
  if scales:
    cs = jnp.asarray(np.concatenate(scales), jnp.float32)
  return Normalizer(theta_mean=tm, theta_std=ts, f_mean=fm, f_std=fs, l_mean=lm, l_std=ls,
                    context_scale=cs)


# ------------------------------------------------- context (rates and directions)


def context_size(cfg: MAEConfig, n_muscles: int) -> int:
  """``2·n·k [+ n]``: the rates and directions an MAE reads (0 for the static MAE)."""
  return 2 * n_muscles * int(cfg.history) + (n_muscles if cfg.direction_memory else 0)


def reads_context(cfg: MAEConfig) -> bool:
  """Whether the network reads a context (rates or directions): not the paper's MAE."""
  return bool(cfg.history) or bool(cfg.direction_memory)


# ------------------------------------------------------------------------------- model


class MAENet(nn.Module):
  """The MLP of the MAE: ``x ↦ W_out σ(… σ(W_1 x + b_1) …) + b_out``."""

  hidden_sizes: tuple[int, ...]
  activation: str
  out_dim: int

  @nn.compact
  def __call__(self, x: Array) -> Array:
    act = ACTIVATIONS[self.activation]
    for i, h in enumerate(self.hidden_sizes):
      x = act(nn.Dense(h, name=f"hidden_{i}")(x))
    return nn.Dense(self.out_dim, name="out")(x)


@struct.dataclass
class MAEModel:
  """A trained MAE: parameters + normaliser + the config that made them (a pytree).

  Attributes:
    params: Flax parameters of :class:`MAENet`.
    normalizer: the fitted :class:`Normalizer`.
    config: :class:`MAEConfig` (static).
    n_joints: ``θ`` size (static).
    n_muscles: ``f`` and ``l`` size (static).
    joint_names: joint names of the body it was trained on (static).
    muscle_names: muscle names (static).
    elastic: a change of the elastic elements learnt online
      (:class:`~mjx_musc.model.elastic.ElasticCorrection` ``a(f)``; ``None``: the body the
      network was trained on). :func:`predict` then feeds the network ``l − a(f)`` and
      returns ``l̂ + a(f)``: ``h_l(θ, f) + a(f)``, ``h_θ(f, l − a(f))``, ``h_f(θ, l − a(f̂₀))``.
  """

  params: Any
  normalizer: Normalizer
  config: MAEConfig = struct.field(pytree_node=False)
  n_joints: int = struct.field(pytree_node=False)
  n_muscles: int = struct.field(pytree_node=False)
  joint_names: tuple[str, ...] = struct.field(pytree_node=False, default=())
  muscle_names: tuple[str, ...] = struct.field(pytree_node=False, default=())
  elastic: ElasticCorrection | None = None


def _net(cfg: MAEConfig, n_joints: int, n_muscles: int) -> MAENet:
  return MAENet(hidden_sizes=cfg.hidden_sizes, activation=cfg.activation,
                out_dim=n_joints + 2 * n_muscles)


def init_model(cfg: MAEConfig, normalizer: Normalizer, *, n_joints: int, n_muscles: int,
               joint_names: Sequence[str] = (), muscle_names: Sequence[str] = ()
               ) -> MAEModel:
  """A freshly initialised :class:`MAEModel` (``cfg.seed``); ``cfg`` is range-checked."""
  check_mae_config(cfg)
  x = jnp.zeros((1, n_joints + 2 * n_muscles + context_size(cfg, n_muscles) + 3), jnp.float32)
  params = _net(cfg, n_joints, n_muscles).init(jax.random.PRNGKey(cfg.seed), x)["params"]
  return MAEModel(params=params, normalizer=normalizer, config=cfg, n_joints=n_joints,
                  n_muscles=n_muscles, joint_names=tuple(joint_names),
                  muscle_names=tuple(muscle_names))


def forward_z(params: Any, cfg: MAEConfig, n_joints: int, n_muscles: int, zt: Array,
              zf: Array, zl: Array, mask: Array, zc: Array | None = None
              ) -> tuple[Array, Array, Array]:
  """Normalised forward pass ``(ẑ_θ, ẑ_f, ẑ_l)`` of ``(z_θ, z_f, z_l)``. ``mask`` broadcasts to ``(..., 3)``; masked inputs are
  replaced by 0 (``jnp.where``: never read). ``zc``: the normalised rates and directions
  ``(..., 2·n·k [+ n])`` of an MAE that reads them (``None``: 0, at rest; ignored by a static
  MAE)."""
  batch = jnp.broadcast_shapes(zt.shape[:-1], zf.shape[:-1], zl.shape[:-1], mask.shape[:-1])
  mask = jnp.broadcast_to(mask.astype(jnp.float32), batch + (3,))
  given = mask > 0.5
  parts = [jnp.where(given[..., k:k + 1], jnp.broadcast_to(z, batch + z.shape[-1:]), 0.0)
           for k, z in enumerate((zt, zf, zl))]
  context = []
  if reads_context(cfg):
    size = context_size(cfg, n_muscles)
    context = [jnp.zeros(batch + (size,), jnp.float32) if zc is None
               else jnp.broadcast_to(zc, batch + (size,))]
  x = jnp.concatenate(parts + context + [mask], axis=-1)
  y = _net(cfg, n_joints, n_muscles).apply({"params": params}, x)
  if cfg.residual:
    y = y + jnp.concatenate(parts, axis=-1)
  return y[..., :n_joints], y[..., n_joints:n_joints + n_muscles], y[..., n_joints + n_muscles:]


def predict(model: MAEModel, theta: Array, f: Array, l: Array, mask: Array | Sequence[int],
            context: Array | None = None) -> tuple[Array, Array, Array]:
  """All three modalities from the given ones, in physical units.

  Args:
    model: the MAE.
    theta: ``(..., n_joints)`` joint angles, rad (ignored where masked).
    f: ``(..., n)`` tensions, N (ignored where masked).
    l: ``(..., n)`` muscle lengths, m (ignored where masked).
    mask: ``(3,)`` or ``(..., 3)``, 1 = given, order ``(θ, f, l)``.
    context: the rates and directions ``(..., 2·n·k [+ n])`` of an MAE that reads them, in
      physical units (:func:`sequence_context`, :func:`dataset_context`; ``None``: at rest).
      A static MAE ignores it.

  Returns:
    ``(θ̂, f̂, l̂)``.
  """
  if model.elastic is not None:
    return _predict_elastic(model, theta, f, l, mask, context)
  nz = model.normalizer
  zt, zf, zl = nz.normalize(jnp.asarray(theta, jnp.float32), jnp.asarray(f, jnp.float32),
                            jnp.asarray(l, jnp.float32))
  zc = None
  if reads_context(model.config) and context is not None:
    zc = context_z(context, nz.context_scale)
  y = forward_z(model.params, model.config, model.n_joints, model.n_muscles, zt, zf, zl,
                 jnp.asarray(mask), zc)
  return nz.denormalize(*y)


def _predict_elastic(model: MAEModel, theta: Array, f: Array, l: Array,
                     mask: Array | Sequence[int], context: Array | None = None
                     ) -> tuple[Array, Array, Array]:
  """:func:`predict` of an MAE with an elastic correction ``a`` (:attr:`MAEModel.elastic`):
  the network sees ``l − a(f)`` and its ``l̂`` gets ``+ a(f)``. Where ``f`` is predicted
  (``h_f``) the network's own ``f̂₀`` of ``l`` stands in for ``f`` inside ``a`` (one pass:
  iterating ``f ← h_f(θ, l − a(f))`` diverges once ``|a'(f)·∂f/∂l| > 1``, and Newton's
  method on the learnt relation did not converge either; docs/mae.md)."""
  base, a = model.replace(elastic=None), model.elastic
  f = jnp.asarray(f, jnp.float32)
  l = jnp.asarray(l, jnp.float32)
  mask = jnp.asarray(mask)
  f_given = mask[..., 1:2] > 0.5
  _, f0, _ = predict(base, theta, f, l, mask, context)
  f_in = jnp.where(f_given, f, f0)
  theta_hat, f_hat, l_hat = predict(base, theta, f, l - a(f_in), mask, context)
  return theta_hat, f_hat, l_hat + a(jnp.where(f_given, f, f_hat))


def h_l(model: MAEModel) -> Callable[[Array, Array], Array]:
  """``h_l(θ, f) → l`` (mask (1, 1, 0)); the signature of :mod:`mjx_musc.model.body_model`."""
  def fn(theta: Array, f: Array) -> Array:
    l = jnp.zeros(jnp.shape(f)[:-1] + (model.n_muscles,), jnp.float32)
    return predict(model, theta, f, l, jnp.asarray(MASK_L_FROM_THETA_F))[2]
  return fn


def h_theta(model: MAEModel) -> Callable[[Array, Array], Array]:
  """EST: ``h_θ(f, l) → θ_est`` (mask (0, 1, 1))."""
  def fn(f: Array, l: Array) -> Array:
    theta = jnp.zeros(jnp.shape(f)[:-1] + (model.n_joints,), jnp.float32)
    return predict(model, theta, f, l, jnp.asarray(MASK_THETA_FROM_F_L))[0]
  return fn


def h_f(model: MAEModel) -> Callable[[Array, Array], Array]:
  """``h_f(θ, l) → f`` (mask (1, 0, 1))."""
  def fn(theta: Array, l: Array) -> Array:
    f = jnp.zeros(jnp.shape(l)[:-1] + (model.n_muscles,), jnp.float32)
    return predict(model, theta, f, l, jnp.asarray(MASK_F_FROM_L_THETA))[1]
  return fn


def est(model: MAEModel, f: Array, l: Array) -> Array:
  """``θ_est = h_θ(f, l)`` (the paper's EST)."""
  return h_theta(model)(f, l)


@functools.partial(jax.jit, static_argnames=("f_min", "reg", "iterations"))
def batch_ctrl(model: MAEModel, body: Body, params: Any, thetas: Array, *, f_min: float = 20.0,
               reg: float = 1e-6, iterations: int = 400) -> body_model.CtrlSolution:
  """CTRL through the MAE (paper §II-B) for a batch of targets ``θ_ref``.

  :func:`mjx_musc.model.body_model.ctrl_solution` with the MAE's ``h_l``, vmapped: per target
  ``τ(θ_ref)`` by MJX inverse dynamics of the nominal body at rest, ``G = ∂h_l/∂θ``
  through the MAE, the projected-gradient tension solve (``min ‖τ + Gᵀf‖² + λ‖f‖²``,
  ``f ≥ f_min``, fixed ``iterations``) and ``l_ref = h_l(θ_ref, f_ref) + l_comp(f_ref)``.
  One compile per (body spec, batch size, constants); the MAE's weights, the body's MJX
  model and ``params`` are traced.

  Args:
    model: the MAE.
    body: the nominal body.
    params: unbatched :class:`~mjx_musc.sim.params.SimParams` (stiffness-control constants).
    thetas: ``(B, n_joints)`` targets, rad.
    f_min: lower tension bound, N.
    reg: ``λ``.
    iterations: solver iterations.

  Returns:
    The :class:`~mjx_musc.model.body_model.CtrlSolution` (leading axis ``B``).
  """
  h = h_l(model)
  return jax.vmap(lambda th: body_model.ctrl_solution(body, params, h, th, f_min=f_min, reg=reg,
                                                      iterations=iterations))(thetas)


@struct.dataclass
class MAEBodyModel(body_model.BodyModel):
  """The trained MAE as the robot's body model: ``h_l`` and EST ``h_θ`` of :attr:`mae`,
  CTRL through them (:meth:`~mjx_musc.model.body_model.BodyModel.ctrl`, as
  :func:`batch_ctrl`). The MAE's weights are traced data.

  Attributes:
    mae: the MAE.
  """

  mae: MAEModel

  kind: ClassVar[str] = "mae"

  def h_l(self, theta: Array, f: Array) -> Array:
    return h_l(self.mae)(theta, f)

  def h_theta(self, f: Array, l: Array) -> Array:
    return h_theta(self.mae)(f, l)

  def est_sequence(self, f: Array, l: Array) -> Array:
    """EST over recorded sequences ``(..., T, n)``: a history MAE reads each keyframe's
    rates (:func:`sequence_context`), the static MAE is :meth:`h_theta`."""
    m = self.mae
    if not reads_context(m.config):
      return self.h_theta(f, l)
    theta = jnp.zeros(jnp.shape(f)[:-1] + (m.n_joints,), jnp.float32)
    return predict(m, theta, f, l, jnp.asarray(MASK_THETA_FROM_F_L),
                   sequence_context(f, l, m.config.history, m.config.direction_memory))[0]


def mae_body_model(model: MAEModel, body: Body, nominal: SimParams, *, f_min: float = 20.0,
                   reg: float = 1e-6, iterations: int = 400) -> MAEBodyModel:
  """The trained MAE as the robot's body model: CTRL in the body models' one chunked
  program (:meth:`~mjx_musc.model.body_model.BodyModel.ctrl`; the same solve as
  :func:`batch_ctrl`, whose program is per batch size)."""
  return MAEBodyModel(body=body, nominal=nominal, mae=model,
                      settings=body_model.CtrlSettings(f_min=f_min, reg=reg,
                                                       iterations=iterations))


# ----------------------------------------------------------------------------- metrics


def check_compatible(ds: Dataset, nj: int, n: int, what: str) -> None:
  if ds.n_joints != nj or ds.n_muscles != n:
    raise ConfigError(f"{what}: data set has {ds.n_joints} joints and {ds.n_muscles} muscles, "
                      f"the model {nj} and {n}")


@jax.jit
def _predict_tasks(model: MAEModel, theta: Array, f: Array, l: Array, context: Array | None):
  if context is None:
    return (h_theta(model)(f, l), h_l(model)(theta, f), h_f(model)(theta, l))
  z = lambda n: jnp.zeros(jnp.shape(f)[:-1] + (n,), jnp.float32)
  return (predict(model, z(model.n_joints), f, l, jnp.asarray(MASK_THETA_FROM_F_L), context)[0],
          predict(model, theta, f, z(model.n_muscles), jnp.asarray(MASK_L_FROM_THETA_F),
                  context)[2],
          predict(model, theta, z(model.n_muscles), l, jnp.asarray(MASK_F_FROM_L_THETA),
                  context)[1])


def abs_errors(model: MAEModel, ds: Dataset) -> dict[str, np.ndarray]:
  """``|h_θ(f, l) − θ|`` (rad), ``|h_l(θ, f) − l|`` (m) and ``|h_f(θ, l) − f|`` (N) per
  sample and feature of ``ds``: ``{"theta": (N, n_joints), "l": (N, n), "f": (N, n)}``.
  A history MAE reads each sample's measured rates (:func:`dataset_context`)."""
  check_compatible(ds, model.n_joints, model.n_muscles, "evaluate")
  cfg = model.config
  ctx = (jnp.asarray(dataset_context(ds, cfg.history, cfg.direction_memory))
         if reads_context(cfg) else None)
  th, ll, ff = jax.device_get(_predict_tasks(model, jnp.asarray(ds.theta), jnp.asarray(ds.f),
                                             jnp.asarray(ds.l), ctx))
  return {"theta": np.abs(th - ds.theta), "l": np.abs(ll - ds.l), "f": np.abs(ff - ds.f)}


def evaluate(model: MAEModel, test_ds: Dataset) -> dict[str, Any]:
  """Errors of the derived functions on held-out data.

  * EST, ``|h_θ(f, l) − θ|`` in degrees over every (sample, joint): ``est_mean_deg``,
    ``est_median_deg``, ``est_p95_deg``, ``est_max_deg``; per joint ``est_per_joint``
    ``{name: {mean_deg, p95_deg}}``; and ``est_norm_mean_deg``, the mean over samples of
    the Euclidean norm over joints.
  * ``h_l``: ``|h_l(θ, f) − l|`` in mm: ``h_l_mean_mm``, ``h_l_p95_mm``, per muscle mean.
  * ``h_f``: ``|h_f(θ, l) − f|`` in N: ``h_f_mean_N``, ``h_f_p95_N``, per muscle mean.
  """
  if len(test_ds) == 0:
    raise ConfigError("evaluate: empty test set")
  err = abs_errors(model, test_ds)
  deg = np.rad2deg(err["theta"])
  mm_ = err["l"] * 1e3
  jn = model.joint_names or tuple(f"joint_{j}" for j in range(model.n_joints))
  mn = model.muscle_names or tuple(f"muscle_{i}" for i in range(model.n_muscles))
  return {
      "n_samples": len(test_ds),
      "n_scenarios": int(test_ds.scenarios.size),
      "est_mean_deg": float(deg.mean()),
      "est_median_deg": float(np.median(deg)),
      "est_p95_deg": float(np.percentile(deg, 95)),
      "est_max_deg": float(deg.max()),
      "est_norm_mean_deg": float(np.linalg.norm(deg, axis=1).mean()),
      "est_per_joint": {j: {"mean_deg": float(deg[:, i].mean()),
                            "p95_deg": float(np.percentile(deg[:, i], 95))}
                        for i, j in enumerate(jn)},
      "h_l_mean_mm": float(mm_.mean()),
      "h_l_p95_mm": float(np.percentile(mm_, 95)),
      "h_l_per_muscle_mm": {m: float(mm_[:, i].mean()) for i, m in enumerate(mn)},
      "h_f_mean_N": float(err["f"].mean()),
      "h_f_p95_N": float(np.percentile(err["f"], 95)),
      "h_f_per_muscle_N": {m: float(err["f"][:, i].mean()) for i, m in enumerate(mn)},
  }


# ------------------------------------------------------------------------- checkpoints


def _state_tree(model: MAEModel) -> dict[str, Any]:
  nz = model.normalizer
  tree = {"params": model.params,  # a static MAE has no context_scale (None): not saved
          "normalizer": {f.name: getattr(nz, f.name) for f in dataclasses.fields(nz)
                         if getattr(nz, f.name) is not None}}
  if model.elastic is not None:
    tree["elastic"] = {"knots": model.elastic.knots, "offsets": model.elastic.offsets}
  return tree


def _header(model: MAEModel) -> dict[str, Any]:
  header = {"format": FORMAT, "config": model.config.to_dict(), "n_joints": model.n_joints,
            "n_muscles": model.n_muscles, "joint_names": list(model.joint_names),
            "muscle_names": list(model.muscle_names)}
  if model.elastic is not None:
    header["elastic_knots"] = model.elastic.n_knots
  return header


def save_mae(path: str | os.PathLike, model: MAEModel, *, overwrite: bool = False
             ) -> pathlib.Path:
  """Write an orbax checkpoint of ``model`` to the directory ``path``.

  Layout: ``path/state/`` (orbax PyTree checkpoint of the parameters and the
  normaliser) and ``path/mae.json`` (format, :class:`MAEConfig`, sizes, names). The
  whole directory is built under a temporary name beside ``path`` and renamed into
  place, so a reader never sees half a checkpoint.

  Raises:
    ConfigError: if ``path`` exists and ``overwrite`` is false.
  """
  import orbax.checkpoint as ocp

  def write(tmp: pathlib.Path) -> None:
    ocp.PyTreeCheckpointer().save(tmp / STATE_DIR, jax.device_get(_state_tree(model)))
    runs.write_json(tmp / CONFIG_FILE, _header(model))

  return runs.atomic_write_dir(path, write, overwrite=overwrite, what="MAE checkpoint")


def load_mae(path: str | os.PathLike, *, n_joints: int | None = None,
             n_muscles: int | None = None, muscle_names: Sequence[str] | None = None,
             joint_names: Sequence[str] | None = None, config: MAEConfig | None = None,
             body: Any = None) -> MAEModel:
  """Read a checkpoint written by :func:`save_mae`, checking it against expectations.

  Args:
    path: the checkpoint directory.
    n_joints, n_muscles, muscle_names, joint_names: expected sizes/names (``None``: any).
    config: expected architecture (``hidden_sizes``, ``activation``, ``residual``).
    body: a :class:`mjx_musc.sim.body.Body` whose joints and muscles the model must match.

  Raises:
    ConfigError: naming ``path`` and what is missing or mismatched.
  """
  import orbax.checkpoint as ocp

  path = pathlib.Path(path).expanduser().resolve()
  header = runs.read_checkpoint_header(path, what="MAE checkpoint", header=CONFIG_FILE,
                                       state=STATE_DIR, fmt=FORMAT,
                                       written_by="mjx_musc.model.mae.save_mae", article="an")
  cfg = MAEConfig.from_dict(header.get("config", {}), where=f"MAE checkpoint {path}")
  nj, n = int(header["n_joints"]), int(header["n_muscles"])
  names_j, names_m = tuple(header.get("joint_names", ())), tuple(header.get("muscle_names", ()))
  if body is not None:
    joint_names = joint_names or body.spec.joint_names
    muscle_names = muscle_names or body.spec.muscle_names
  problems = []
  if joint_names is not None:
    n_joints = len(joint_names) if n_joints is None else n_joints
  if muscle_names is not None:
    n_muscles = len(muscle_names) if n_muscles is None else n_muscles
  if n_muscles is not None and n != n_muscles:
    problems.append(f"{n} muscles, expected {n_muscles}")
  if n_joints is not None and nj != n_joints:
    problems.append(f"{nj} joints, expected {n_joints}")
  if muscle_names is not None and names_m and tuple(muscle_names) != names_m and not problems:
    problems.append(f"muscles {list(names_m)}, expected {list(muscle_names)}")
  if joint_names is not None and names_j and tuple(joint_names) != names_j and not problems:
    problems.append(f"joints {list(names_j)}, expected {list(joint_names)}")
  if config is not None:
    for f in ARCHITECTURE_FIELDS:
      if getattr(cfg, f) != getattr(config, f):
        problems.append(f"{f} {getattr(cfg, f)!r}, expected {getattr(config, f)!r}")
  if problems:
    raise ConfigError(f"MAE checkpoint {path} is incompatible: " + "; ".join(problems))

  zeros = lambda k: jnp.zeros((k,), jnp.float32)
  c = context_size(cfg, n)
  template = init_model(cfg, Normalizer(zeros(nj), zeros(nj), zeros(n), zeros(n), zeros(n),
                                        zeros(n), zeros(c) if c else None),
                        n_joints=nj, n_muscles=n,
                        joint_names=names_j, muscle_names=names_m)
  k = header.get("elastic_knots")
  if k is not None:  # an MAE updated online with an elastic correction
    template = template.replace(elastic=ElasticCorrection(zeros(int(k)),
                                                          jnp.zeros((n, int(k)), jnp.float32)))
  want = _state_tree(template)
  try:
    state = ocp.PyTreeCheckpointer().restore(path / STATE_DIR)
  except Exception as e:  # noqa: BLE001  (orbax raises many types for a bad directory)
    raise ConfigError(f"MAE checkpoint {path}: cannot restore {STATE_DIR}/: {e}") from e
  got_leaves = dict(_flat(state))
  for key, leaf in _flat(want):
    if key not in got_leaves:
      raise ConfigError(f"MAE checkpoint {path} is incompatible: {key} missing (the "
                        f"checkpoint does not match its {CONFIG_FILE})")
    if tuple(np.shape(got_leaves[key])) != tuple(np.shape(leaf)):
      raise ConfigError(f"MAE checkpoint {path} is incompatible: {key} has shape "
                        f"{tuple(np.shape(got_leaves[key]))}, {CONFIG_FILE} implies "
                        f"{tuple(np.shape(leaf))}")
  extra = sorted(set(got_leaves) - {k for k, _ in _flat(want)})
  if extra:
    raise ConfigError(f"MAE checkpoint {path} is incompatible: unexpected leaves {extra}")
  restored = jax.tree_util.tree_unflatten(
      jax.tree_util.tree_structure(want),
      [jnp.asarray(got_leaves[k], jnp.float32) for k, _ in _flat(want)])
  nz = Normalizer(**restored["normalizer"])
  elastic = None if k is None else ElasticCorrection(**restored["elastic"])
  return template.replace(params=restored["params"], normalizer=nz, elastic=elastic)


def _flat(tree: Any) -> list[tuple[str, Any]]:
  return [(jax.tree_util.keystr(p), v) for p, v in jax.tree_util.tree_leaves_with_path(tree)]
