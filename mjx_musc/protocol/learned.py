"""LEARNED: a compensation network mapping what the robot measures in a teaching to ``Δl``.

Beyond the paper (docs/design.md §5): the paper's methods add fixed terms; LEARNED adds
what a small network (Flax) makes of them. Per keyframe ``t`` it reads only what the robot
has — the paper's three terms relative to CTRL's ``f_ref`` (``Δl_e, Δl_h, Δl_s``), the
same terms relative to the measured unpushed original (the ``-O`` terms), and
``θ_est − θ_ref`` — over a window of ``2w + 1`` keyframes, and sends

    Δl_t = Δl_base,t + c_t,   c_t = b_t · tanh(s · g_φ(x_{t−w}, …, x_{t+w}) / b_t),
    b_t = β · |Δl_base,t| + c_min,

with ``Δl_base`` the ``base`` method's ``Δl`` (default ``ALL-O``), ``g_φ`` an MLP whose
last layer starts at zero (so an untrained network is its base method), ``s`` the output
scale (``output_scale_mm``) and ``b`` the bound on the correction, per muscle and keyframe
(``β`` = ``bound_fraction``, ``c_min`` = ``bound_floor_mm``): whatever the input,
``|c_t| < b_t``. It never sees ``θ_data``. At use, a keyframe whose features leave the
training range ``[lo − m w, hi + m w]``, ``w = max(hi − lo, feature_scale)`` (``m`` = the comparison's
``experiment.compensation.fallback_margin``) sends ALL-O's ``Δl`` instead
(:func:`outside_training_range`). Training is in
:mod:`mjx_musc.protocol.learned_training` (through the differentiable reproduction).

Symbols: ``x_t`` (:func:`features`, ``F = 6 n + n_joints`` per keyframe: mm and degrees,
divided by ``feature_scale``), ``w`` = ``window``, ``φ`` = ``params``, ``lo``/``hi`` =
``feature_lo``/``feature_hi`` (each raw feature's range over the training teachings).
A checkpoint from before the bound (no ``bound_fraction`` in its spec, no ranges in its
state) loads unbounded and without fallback, as it was trained; the comparison says so.

A checkpoint (:func:`save_learned`, :func:`load_learned`) is a directory: ``state/``
(orbax PyTree of ``params`` and ``feature_scale``) and ``compensation.json`` (format,
network spec, names, and what it was trained on).
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc import runs
from mjx_musc.errors import ConfigError
from mjx_musc.protocol import compensation
from mjx_musc.schema import check_positive

Array = jax.Array
FORMAT = "mjx_musc.learned_compensation/1"
CONFIG_FILE = "compensation.json"
STATE_DIR = "state"
#: The methods LEARNED can start from: its ``Δl`` is theirs plus the network's output.
BASES = ("ALL-O", "ALL", "NONE")
#: Feature groups per keyframe, in order (each ``n`` wide, then ``θ_est − θ_ref``).
FEATURE_GROUPS = ("delta_l_e", "delta_l_h", "delta_l_s", "delta_l_e_orig", "delta_l_h_orig",
                  "delta_l_s_orig", "theta_est_minus_ref")


@dataclasses.dataclass
class LearnedNetworkConfig:
  """The compensation network (``experiment.network`` of ``experiment=learn_compensation``).

  Attributes:
    hidden_sizes: widths of the MLP's hidden layers (swish).
    window: ``w``: keyframes on each side of ``t`` the network reads (edges repeat).
    base: the method whose ``Δl`` the network corrects (:data:`BASES`; ``NONE``: from
      ``l_ref`` alone).
    output_scale_mm: ``s``: the network's output unit, mm.
    bound_fraction: ``β``: the correction is bounded by ``β`` times the base's ``|Δl|``
      plus ``bound_floor_mm`` (``null``: unbounded, as before the bound).
    bound_floor_mm: ``c_min``: the bound where the base sends nothing, mm.
    seed: initialisation seed.
  """

  hidden_sizes: list[int] = dataclasses.field(default_factory=lambda: [128, 128])
  window: int = 2
  base: str = "ALL-O"
  output_scale_mm: float = 1.0
  bound_fraction: float | None = 0.5
  bound_floor_mm: float = 2.0
  seed: int = 0


def check_network(cfg: LearnedNetworkConfig, where: str) -> None:
  """Range checks of the network config (``<where>.<field>``)."""
  if not cfg.hidden_sizes or any(int(h) != h or h < 1 for h in cfg.hidden_sizes):
    raise ConfigError(f"{where}.hidden_sizes must list positive integers, got "
                      f"{cfg.hidden_sizes}")
  if int(cfg.window) != cfg.window or cfg.window < 0:
    raise ConfigError(f"{where}.window must be an integer >= 0, got {cfg.window}")
  if cfg.base not in BASES:
    raise ConfigError(f"{where}.base must be one of {list(BASES)}, got {cfg.base!r}")
  check_positive(f"{where}.output_scale_mm", cfg.output_scale_mm)
  if cfg.bound_fraction is not None and not cfg.bound_fraction >= 0:
    raise ConfigError(f"{where}.bound_fraction must be >= 0 (or null: unbounded), got "
                      f"{cfg.bound_fraction}")
  check_positive(f"{where}.bound_floor_mm", cfg.bound_floor_mm)


@dataclasses.dataclass
class LearnedSourceConfig:
  """Where a comparison's LEARNED comes from (``experiment.compensation``).

  Attributes:
    checkpoint: ``compensation/`` of an ``experiment=learn_compensation`` run; set, it
      adds ``LEARNED`` to the methods (``null``: no LEARNED).
    fallback_margin: ``m``: a keyframe whose features leave the training range widened by
      ``m`` times its width on each side sends ALL-O's ``Δl`` instead of the network's
      (``null``: never fall back).
  """

  checkpoint: str | None = None
  fallback_margin: float | None = 0.1


@dataclasses.dataclass(frozen=True)
class LearnedSpec:
  """Static description of a compensation network (hashed by content under ``jit``).

  Attributes:
    hidden_sizes: hidden widths.
    window: ``w``.
    base: the base method (:data:`BASES`).
    output_scale_mm: ``s``, mm.
    muscle_names: the ``n`` muscles, in the body's order.
    joint_names: the ``n_joints`` joints.
    bound_fraction: ``β`` (``None``: unbounded, a checkpoint from before the bound).
    bound_floor_mm: ``c_min``, mm.
    has_ranges: the checkpoint holds the features' training ranges.
    fallback_margin: ``m`` at use (``None``: no fallback); set by the run, not saved.
  """

  hidden_sizes: tuple[int, ...]
  window: int
  base: str
  output_scale_mm: float
  muscle_names: tuple[str, ...]
  joint_names: tuple[str, ...]
  bound_fraction: float | None = None
  bound_floor_mm: float = 2.0
  has_ranges: bool = False
  fallback_margin: float | None = None

  @property
  def n_features(self) -> int:
    """``F``: features per keyframe."""
    return 6 * len(self.muscle_names) + len(self.joint_names)

  def to_dict(self) -> dict[str, Any]:
    """The saved spec (``fallback_margin`` is the run's, not the checkpoint's)."""
    return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in dataclasses.fields(self) if f.name != "fallback_margin"}


@struct.dataclass
class LearnedCompensation:
  """A compensation network: a pytree (``params``, ``feature_scale`` traced) with its spec.

  Attributes:
    params: the MLP's parameters ``φ``.
    feature_scale: ``(F,)`` each feature is divided by it (its spread over the training
      teachings).
    feature_lo, feature_hi: ``(F,)`` each raw feature's range over the training teachings
      (``∓inf`` where unknown: a checkpoint from before the bound).
    spec: static network description.
  """

  params: Any
  feature_scale: Array
  feature_lo: Array
  feature_hi: Array
  spec: LearnedSpec = struct.field(pytree_node=False)


class _MLP(nn.Module):
  hidden_sizes: tuple[int, ...]
  n_out: int

  @nn.compact
  def __call__(self, x: Array) -> Array:
    for h in self.hidden_sizes:
      x = jax.nn.swish(nn.Dense(h)(x))
    # Zero at start: an untrained network sends its base method's commands.
    return nn.Dense(self.n_out, kernel_init=nn.initializers.zeros)(x)


def _mlp(spec: LearnedSpec) -> _MLP:
  return _MLP(hidden_sizes=tuple(spec.hidden_sizes), n_out=len(spec.muscle_names))


def init_learned(cfg: LearnedNetworkConfig, *, muscle_names: Sequence[str],
                 joint_names: Sequence[str], feature_scale: Array | None = None,
                 feature_range: tuple[Array, Array] | None = None) -> LearnedCompensation:
  """A fresh network (``cfg.seed``): it sends ``cfg.base``'s commands until trained.

  Args:
    feature_scale: ``(F,)`` (:func:`feature_spread`; default ones).
    feature_range: ``(lo, hi)``, each ``(F,)`` (:func:`feature_range`; default none: the
      network never falls back).

  Raises:
    ConfigError: a bad ``cfg`` (:func:`check_network`).
  """
  check_network(cfg, "network")
  spec = LearnedSpec(hidden_sizes=tuple(int(h) for h in cfg.hidden_sizes),
                     window=int(cfg.window), base=cfg.base,
                     output_scale_mm=float(cfg.output_scale_mm),
                     muscle_names=tuple(muscle_names), joint_names=tuple(joint_names),
                     bound_fraction=(None if cfg.bound_fraction is None
                                     else float(cfg.bound_fraction)),
                     bound_floor_mm=float(cfg.bound_floor_mm),
                     has_ranges=feature_range is not None)
  x = jnp.zeros((1, (2 * spec.window + 1) * spec.n_features), jnp.float32)
  params = _mlp(spec).init(jax.random.PRNGKey(cfg.seed), x)["params"]
  f = spec.n_features
  scale = (jnp.ones((f,), jnp.float32) if feature_scale is None
           else jnp.asarray(feature_scale, jnp.float32))
  lo, hi = ((jnp.full((f,), -jnp.inf), jnp.full((f,), jnp.inf)) if feature_range is None
            else (jnp.asarray(feature_range[0]), jnp.asarray(feature_range[1])))
  return LearnedCompensation(params=params, feature_scale=scale,
                             feature_lo=jnp.asarray(lo, jnp.float32),
                             feature_hi=jnp.asarray(hi, jnp.float32), spec=spec)


def features(terms: compensation.CompensationTerms,
             terms_orig: compensation.CompensationTerms, theta_ref: Array) -> Array:
  """``x_t``: what the network reads per keyframe, ``(..., T, F)`` in mm and degrees
  (order :data:`FEATURE_GROUPS`).

  Args:
    terms: the paper's terms of the teachings (relative to ``f_ref``), ``(..., T, ...)``.
    terms_orig: the same relative to the measured unpushed original (the ``-O`` terms).
    theta_ref: ``(T, n_joints)`` the original motion's targets, rad.
  """
  mm = lambda x: 1e3 * jnp.asarray(x)
  parts = [mm(t.term(k)) for t in (terms, terms_orig) for k in compensation.TERMS]
  dtheta = jnp.rad2deg(jnp.asarray(terms.theta_est) - jnp.asarray(theta_ref))
  return jnp.concatenate(parts + [dtheta], axis=-1)


def feature_spread(x: Array | np.ndarray) -> np.ndarray:
  """``(F,)`` the standard deviation of each feature over all rows and keyframes of
  ``x`` ``(..., T, F)``, floored at 1e-3 (1 µm, 0.001°): :attr:`feature_scale`."""
  x = np.asarray(x, np.float64).reshape(-1, np.shape(x)[-1])
  return np.maximum(x.std(axis=0), 1e-3).astype(np.float32)


def feature_range(x: Array | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """``(lo, hi)``, each ``(F,)``: each feature's minimum and maximum over all rows and
  keyframes of ``x`` ``(..., T, F)`` (raw, before ``feature_scale``): ``feature_lo/hi``."""
  x = np.asarray(x, np.float64).reshape(-1, np.shape(x)[-1])
  return x.min(axis=0).astype(np.float32), x.max(axis=0).astype(np.float32)


def outside_training_range(lc: LearnedCompensation, x: Array) -> Array:
  """``(..., T)`` bool: keyframes where some raw feature of ``x`` ``(..., T, F)`` leaves
  ``[lo − m w, hi + m w]`` with ``w = max(hi − lo, feature_scale)`` (``m`` =
  ``spec.fallback_margin``; the spread as a floor, so that a feature constant in training,
  e.g. a limiter term that stayed 0, does not fall back on float noise); all False without
  a margin or without ranges."""
  if lc.spec.fallback_margin is None or not lc.spec.has_ranges:
    return jnp.zeros(jnp.shape(x)[:-1], bool)
  width = jnp.maximum(lc.feature_hi - lc.feature_lo, lc.feature_scale)
  m = lc.spec.fallback_margin
  out = (x < lc.feature_lo - m * width) | (x > lc.feature_hi + m * width)
  return jnp.any(out, axis=-1)


def bounded_correction(c: Array, base: Array, fraction: float | None,
                       floor_mm: float) -> Array:
  """``b · tanh(c / b)`` with ``b = fraction · |base| + floor``: ``|result| < b`` for any
  ``c`` (m; ``c`` itself where ``fraction`` is ``None``). Its slope at ``c = 0`` is 1, so
  small corrections pass unchanged."""
  if fraction is None:
    return c
  b = fraction * jnp.abs(base) + 1e-3 * floor_mm
  return b * jnp.tanh(c / b)


def _window(x: Array, w: int) -> Array:
  """``(..., T, F)`` → ``(..., T, (2w+1) F)``: keyframes ``t−w … t+w``, edges repeated."""
  if w == 0:
    return x
  t = x.shape[-2]
  idx = jnp.clip(jnp.arange(t)[:, None] + jnp.arange(-w, w + 1)[None], 0, t - 1)  # (T, 2w+1)
  win = jnp.take(x, idx, axis=-2)  # (..., T, 2w+1, F)
  return win.reshape(x.shape[:-2] + (t, (2 * w + 1) * x.shape[-1]))


def base_delta_l(base: str, terms: compensation.CompensationTerms,
                 terms_orig: compensation.CompensationTerms) -> Array:
  """``Δl_base`` ``(..., T, n)``, m: the sum of the base method's terms (zero for NONE)."""
  if base == "NONE":
    return jnp.zeros_like(jnp.asarray(terms.delta_l_e))
  t = terms_orig if base.endswith("-O") else terms
  return t.delta_l_e + t.delta_l_h + t.delta_l_s


def delta_l(lc: LearnedCompensation, terms: compensation.CompensationTerms,
            terms_orig: compensation.CompensationTerms, theta_ref: Array) -> Array:
  """LEARNED's ``Δl = Δl_base + c`` (the bounded correction, module docstring),
  ``(..., T, n)``, m; ALL-O's ``Δl`` at the keyframes outside the training range."""
  dl, _ = delta_l_and_fallback(lc, terms, terms_orig, theta_ref)
  return dl


def delta_l_and_fallback(lc: LearnedCompensation, terms: compensation.CompensationTerms,
                         terms_orig: compensation.CompensationTerms, theta_ref: Array
                         ) -> tuple[Array, Array]:
  """``(Δl (..., T, n), fell_back (..., T) bool)``: :func:`delta_l` and where it sent
  ALL-O's ``Δl`` because a feature left the training range."""
  raw = features(terms, terms_orig, theta_ref)
  out = _mlp(lc.spec).apply({"params": lc.params}, _window(raw / lc.feature_scale,
                                                           lc.spec.window))
  base = base_delta_l(lc.spec.base, terms, terms_orig)
  c = bounded_correction(1e-3 * lc.spec.output_scale_mm * out, base, lc.spec.bound_fraction,
                         lc.spec.bound_floor_mm)
  fell_back = outside_training_range(lc, raw)
  dl = jnp.where(fell_back[..., None], base_delta_l("ALL-O", terms, terms_orig), base + c)
  return dl, fell_back


#: Share of LEARNED's keyframes sent as ALL-O above which a run warns.
WARN_FALLBACK_SHARE = 0.2


def fallback_report(lc: LearnedCompensation, fell_back: np.ndarray | None,
                    labels: Sequence[str], valid: np.ndarray | None = None) -> dict[str, Any]:
  """How often LEARNED fell back to ALL-O (features outside its training range), per
  limiter setting, with a one-line ``message`` (a WARNING above
  :data:`WARN_FALLBACK_SHARE`).

  Args:
    fell_back: ``(L, N, T)`` bool (``TeachingResult.learned_fallback``).
    labels: the ``L`` limiter settings' names (``off``, ``on``).
    valid: ``(L, N)`` the teachings counted (default all; a run leaves out non-finite ones).
  """
  spec = lc.spec
  out: dict[str, Any] = {"margin": spec.fallback_margin, "has_ranges": spec.has_ranges,
                         "bounded": spec.bound_fraction is not None,
                         "bound_fraction": spec.bound_fraction,
                         "bound_floor_mm": spec.bound_floor_mm, "share": {}}
  if not spec.has_ranges:
    out["message"] = ("LEARNED: its checkpoint holds no feature ranges (made before the "
                      "bound): it never falls back to ALL-O"
                      + ("" if out["bounded"] else " and its correction is unbounded"))
    return out
  if spec.fallback_margin is None:
    out["message"] = "LEARNED: fallback off (experiment.compensation.fallback_margin=null)"
    return out
  fb = np.asarray(fell_back, bool)
  ok = np.ones(fb.shape[:2], bool) if valid is None else np.asarray(valid, bool)
  shares = {label: float(np.mean(fb[i][ok[i]])) if ok[i].any() else float("nan")
            for i, label in enumerate(labels)}
  out["share"] = shares
  text = ", ".join(f"{100 * v:.1f} % limiter {k}" for k, v in shares.items())
  high = bool(np.nanmax(list(shares.values()), initial=0.0) > WARN_FALLBACK_SHARE)
  out["message"] = ((f"WARNING: LEARNED left its training range at more than "
                     f"{100 * WARN_FALLBACK_SHARE:.0f} % of the keyframes and sent ALL-O's "
                     f"commands there: " if high else
                     "LEARNED fell back to ALL-O (features outside the training range) at ")
                    + f"{text} of the keyframes (margin {spec.fallback_margin:g})")
  out["warning"] = high
  return out


def body_model_fingerprint(model: Any) -> str:
  """SHA-256 of a body model's arrays and kind: LEARNED's features are its terms, so a
  comparison checks that it runs the model the network was trained with (by content, not
  by the checkpoint's path)."""
  import hashlib

  h = hashlib.sha256(str(getattr(model, "kind", type(model).__name__)).encode())
  for leaf in jax.tree.leaves(model):
    a = np.ascontiguousarray(np.asarray(leaf))
    h.update(str((a.dtype, a.shape)).encode())
    h.update(a.tobytes())
  return h.hexdigest()


# -------------------------------------------------------------------------- checkpoint


def save_learned(path: str | os.PathLike, lc: LearnedCompensation, *,
                 trained_on: Mapping[str, Any] | None = None, overwrite: bool = False
                 ) -> pathlib.Path:
  """Write an orbax checkpoint of ``lc`` to the directory ``path`` (built beside it and
  renamed into place: :func:`mjx_musc.runs.atomic_write_dir`).

  Args:
    trained_on: what it was trained on (body model, teachings, seeds), kept in
      ``compensation.json`` for the runs that load it.

  Raises:
    ConfigError: ``path`` exists and ``overwrite`` is false.
  """
  import orbax.checkpoint as ocp

  header = {"format": FORMAT, "spec": lc.spec.to_dict(), "trained_on": dict(trained_on or {})}

  def write(tmp: pathlib.Path) -> None:
    state = {"params": lc.params, "feature_scale": lc.feature_scale,
             "feature_lo": lc.feature_lo, "feature_hi": lc.feature_hi}
    ocp.PyTreeCheckpointer().save(tmp / STATE_DIR, jax.device_get(state))
    runs.write_json(tmp / CONFIG_FILE, header)

  return runs.atomic_write_dir(path, write, overwrite=overwrite,
                               what="compensation checkpoint")


def read_header(path: str | os.PathLike) -> dict[str, Any]:
  """``compensation.json`` of a checkpoint.

  Raises:
    ConfigError: naming ``path``: missing, not a checkpoint, another format.
  """
  return runs.read_checkpoint_header(
      path, what="compensation checkpoint", header=CONFIG_FILE, state=STATE_DIR, fmt=FORMAT,
      written_by="mjx-musc experiment=learn_compensation")


def load_learned(path: str | os.PathLike, *, muscle_names: Sequence[str] | None = None,
                 joint_names: Sequence[str] | None = None) -> LearnedCompensation:
  """Read a checkpoint of :func:`save_learned`, checked against the body's names.

  Raises:
    ConfigError: naming ``path`` and what is missing or does not match.
  """
  import orbax.checkpoint as ocp

  path = pathlib.Path(path).expanduser().resolve()
  header = read_header(path)
  s = header.get("spec", {})
  try:
    spec = LearnedSpec(hidden_sizes=tuple(int(h) for h in s["hidden_sizes"]),
                       window=int(s["window"]), base=str(s["base"]),
                       output_scale_mm=float(s["output_scale_mm"]),
                       muscle_names=tuple(s["muscle_names"]), joint_names=tuple(s["joint_names"]),
                       # Absent from checkpoints made before the bound: unbounded, no ranges.
                       bound_fraction=(None if s.get("bound_fraction") is None
                                       else float(s["bound_fraction"])),
                       bound_floor_mm=float(s.get("bound_floor_mm", 2.0)),
                       has_ranges=bool(s.get("has_ranges", False)))
  except (KeyError, TypeError, ValueError) as e:
    raise ConfigError(f"compensation checkpoint {path}: {CONFIG_FILE} spec incomplete ({e})"
                      ) from None
  for what, want, got in (("muscles", muscle_names, spec.muscle_names),
                          ("joints", joint_names, spec.joint_names)):
    if want is not None and tuple(want) != got:
      raise ConfigError(f"compensation checkpoint {path} is for {what} {list(got)}, the body "
                        f"has {list(want)}")
  template = init_learned(LearnedNetworkConfig(
      hidden_sizes=list(spec.hidden_sizes), window=spec.window, base=spec.base,
      output_scale_mm=spec.output_scale_mm), muscle_names=spec.muscle_names,
      joint_names=spec.joint_names)
  want = {"params": template.params, "feature_scale": template.feature_scale}
  if spec.has_ranges:
    want.update(feature_lo=template.feature_lo, feature_hi=template.feature_hi)
  try:
    state = ocp.PyTreeCheckpointer().restore(path / STATE_DIR)
  except Exception as e:  # noqa: BLE001  (orbax raises many types for a bad directory)
    raise ConfigError(f"compensation checkpoint {path}: cannot restore {STATE_DIR}/: {e}"
                      ) from e
  flat_want = jax.tree_util.tree_leaves_with_path(want)
  got = {jax.tree_util.keystr(p): v for p, v in jax.tree_util.tree_leaves_with_path(state)}
  leaves = []
  for p, leaf in flat_want:
    key = jax.tree_util.keystr(p)
    if key not in got or tuple(np.shape(got[key])) != tuple(np.shape(leaf)):
      raise ConfigError(f"compensation checkpoint {path}: {key} missing or of another shape "
                        f"than {CONFIG_FILE} implies")
    leaves.append(jnp.asarray(got[key], jnp.float32))
  restored = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(want), leaves)
  return LearnedCompensation(
      params=restored["params"], feature_scale=restored["feature_scale"],
      feature_lo=restored.get("feature_lo", template.feature_lo),
      feature_hi=restored.get("feature_hi", template.feature_hi), spec=spec)
