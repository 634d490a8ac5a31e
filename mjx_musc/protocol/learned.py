"""LEARNED: a compensation network mapping what the robot measures in a teaching to ``Δl``.

Beyond the paper (docs/design.md §5): the paper's methods add fixed terms; LEARNED adds
what a small network (Flax) makes of them. Per keyframe ``t`` it reads only what the robot
has — the paper's three terms relative to CTRL's ``f_ref`` (``Δl_e, Δl_h, Δl_s``), the
same terms relative to the measured unpushed original (the ``-O`` terms), and
``θ_est − θ_ref`` — over a window of ``2w + 1`` keyframes, and sends

    Δl_t = Δl_base,t + s · g_φ(x_{t−w}, …, x_{t+w}),

with ``Δl_base`` the ``base`` method's ``Δl`` (default ``ALL-O``), ``g_φ`` an MLP whose
last layer starts at zero (so an untrained network is its base method), ``s`` the output
scale (``output_scale_mm``). It never sees ``θ_data``. Training is in
:mod:`mjx_musc.protocol.learned_training` (through the differentiable reproduction).

Symbols: ``x_t`` (:func:`features`, ``F = 6 n + n_joints`` per keyframe: mm and degrees,
divided by ``feature_scale``), ``w`` = ``window``, ``φ`` = ``params``.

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
    seed: initialisation seed.
  """

  hidden_sizes: list[int] = dataclasses.field(default_factory=lambda: [128, 128])
  window: int = 2
  base: str = "ALL-O"
  output_scale_mm: float = 1.0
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


@dataclasses.dataclass
class LearnedSourceConfig:
  """Where a comparison's LEARNED comes from (``experiment.compensation``).

  Attributes:
    checkpoint: ``compensation/`` of an ``experiment=learn_compensation`` run; set, it
      adds ``LEARNED`` to the methods (``null``: no LEARNED).
  """

  checkpoint: str | None = None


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
  """

  hidden_sizes: tuple[int, ...]
  window: int
  base: str
  output_scale_mm: float
  muscle_names: tuple[str, ...]
  joint_names: tuple[str, ...]

  @property
  def n_features(self) -> int:
    """``F``: features per keyframe."""
    return 6 * len(self.muscle_names) + len(self.joint_names)

  def to_dict(self) -> dict[str, Any]:
    return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in dataclasses.fields(self)}


@struct.dataclass
class LearnedCompensation:
  """A compensation network: a pytree (``params``, ``feature_scale`` traced) with its spec.

  Attributes:
    params: the MLP's parameters ``φ``.
    feature_scale: ``(F,)`` each feature is divided by it (its spread over the training
      teachings).
    spec: static network description.
  """

  params: Any
  feature_scale: Array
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
                 joint_names: Sequence[str], feature_scale: Array | None = None
                 ) -> LearnedCompensation:
  """A fresh network (``cfg.seed``): it sends ``cfg.base``'s commands until trained.

  Raises:
    ConfigError: a bad ``cfg`` (:func:`check_network`).
  """
  check_network(cfg, "network")
  spec = LearnedSpec(hidden_sizes=tuple(int(h) for h in cfg.hidden_sizes),
                     window=int(cfg.window), base=cfg.base,
                     output_scale_mm=float(cfg.output_scale_mm),
                     muscle_names=tuple(muscle_names), joint_names=tuple(joint_names))
  x = jnp.zeros((1, (2 * spec.window + 1) * spec.n_features), jnp.float32)
  params = _mlp(spec).init(jax.random.PRNGKey(cfg.seed), x)["params"]
  scale = (jnp.ones((spec.n_features,), jnp.float32) if feature_scale is None
           else jnp.asarray(feature_scale, jnp.float32))
  return LearnedCompensation(params=params, feature_scale=scale, spec=spec)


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
  """LEARNED's ``Δl = Δl_base + s · g_φ(window of x)``, ``(..., T, n)``, m."""
  x = features(terms, terms_orig, theta_ref) / lc.feature_scale
  out = _mlp(lc.spec).apply({"params": lc.params}, _window(x, lc.spec.window))
  return base_delta_l(lc.spec.base, terms, terms_orig) + 1e-3 * lc.spec.output_scale_mm * out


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
    state = {"params": lc.params, "feature_scale": lc.feature_scale}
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
                       muscle_names=tuple(s["muscle_names"]), joint_names=tuple(s["joint_names"]))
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
  return LearnedCompensation(params=restored["params"],
                             feature_scale=restored["feature_scale"], spec=spec)
