"""Motion modification by human teaching: original, teaching, reproduction (paper §III).

The protocol (docs/design.md §5), with keyframes every ``keyframe_period`` (0.2 s):

1. **original**: target joint angles ``θ_ref_t`` (:func:`scripted_motion`); the robot's
   body model gives ``l_ref_t, f_ref_t`` by CTRL (:func:`plan_original`);
2. **teaching**: the same commands ``l_ref_t`` are replayed while the simulated human
   pushes; the tension limiter is on or off. The recording gives ``l_data_t``,
   ``f_data_t``, ``Δl_e,t`` (what the robot sees) and the hidden ``θ_data_t``;
3. **reproduction**: no external force, the limiter off (it is a teaching aid: its
   relaxation enters through ``Δl_e``; left on it would relax a second time wherever
   the reproduction's tensions pass ``f_max``); the commands are ``l_ref_t + Δl_t`` with ``Δl``
   of a compensation method (:mod:`mjx_musc.protocol.compensation`), or CTRL of ``θ_est`` for the
   joint-based THETA (:func:`reproduction_commands`); the hidden ``θ_rep_t`` is recorded.

:func:`teach_and_reproduce` runs all of it for ``N`` teachings × limiter settings × every
method: the original motion and the teachings, then every method's reproduction of
every teaching, through one compiled, vmapped rollout program (fixed-size chunks of the
batch bound the memory); the compensation terms of all teachings in one jitted function.

The robot's body model is a :class:`~mjx_musc.model.body_model.BodyModel`: the trained
MAE (:func:`mjx_musc.model.mae.mae_body_model`) or the exact nominal body
(:func:`mjx_musc.model.body_model.exact_body_model`, for checking the method where its
assumptions hold). It is a pytree passed to the jitted functions as an argument, its
arrays traced.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc import batching
from mjx_musc.model import scenarios
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, learned as learned_lib
from mjx_musc.sim import control, human, rollouts, simulate
from mjx_musc.sim.body import Body
from mjx_musc.errors import ConfigError
from mjx_musc.schema import check_nonneg, check_pair, check_positive
from mjx_musc.sim.params import SimParams, broadcast_params


@dataclasses.dataclass
class MotionConfig:
  """The original motion: waypoints joined by minimum-jerk segments
  (:func:`mjx_musc.protocol.teaching.scripted_motion`).

  Attributes:
    duration: length of the motion, s (``duration / controller.keyframe_period``
      keyframes).
    waypoints: postures as fractions of each joint's posture range (0 = ``posture_low``,
      1 = ``posture_high``), one value per joint of the body.
    times: time of each waypoint, s (increasing).
  """

  duration: float = 14.0
  waypoints: list[list[float]] = dataclasses.field(default_factory=lambda: [
      [0.15, 0.85, 0.75, 0.85, 0.3], [0.15, 0.85, 0.75, 0.85, 0.3],
      [0.5, 0.85, 0.9, 0.5, 0.3], [0.3, 0.95, 0.6, 0.95, 0.3], [0.65, 0.9, 0.95, 0.3, 0.3],
      [0.15, 0.85, 0.75, 0.85, 0.3], [0.15, 0.85, 0.75, 0.85, 0.3]])
  times: list[float] = dataclasses.field(
      default_factory=lambda: [0.0, 1.0, 4.0, 7.0, 10.0, 13.0, 14.0])


@dataclasses.dataclass
class TeachingConfig:
  """The simulated human's pushes during teaching (one random draw per teaching;
  :func:`mjx_musc.sim.human.sample_push_profile`).

  Attributes:
    max_force: largest mean force of a push, N (norm uniform in ``[0, max_force]``,
      direction uniform on the sphere).
    n_pushes: pushes per teaching.
    push_duration: ``[shortest, longest]`` push duration, s.
    push_bandwidth: highest frequency of the pushes' wobble, Hz.
    force_scale: multiplies every push (a traced parameter: sweep it without recompiling).
  """

  max_force: float = 40.0
  n_pushes: int = 3
  push_duration: list[float] = dataclasses.field(default_factory=lambda: [1.5, 4.0])
  push_bandwidth: float = 1.0
  force_scale: float = 1.0


def check_teaching(t: TeachingConfig, where: str) -> None:
  """Range checks of the teacher's pushes."""
  check_nonneg(f"{where}.max_force", t.max_force)
  check_positive(f"{where}.n_pushes", t.n_pushes)
  check_nonneg(f"{where}.push_bandwidth", t.push_bandwidth)
  check_pair(f"{where}.push_duration", t.push_duration, strict_low=True)


Array = jax.Array
#: Teaching rows per call of the compensation terms (one compiled shape for every run).
TERMS_CHUNK = 64


# ------------------------------------------------------------------------ the motion


def min_jerk(s: np.ndarray) -> np.ndarray:
  """Minimum-jerk blend ``10s³ − 15s⁴ + 6s⁵`` of ``s ∈ [0, 1]`` (zero velocity and
  acceleration at both ends)."""
  s = np.clip(s, 0.0, 1.0)
  return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def scripted_motion(body: Body, waypoints: Sequence[Sequence[float]], times: Sequence[float],
                    *, n_keyframes: int, keyframe_period: float,
                    field: str = "experiment.motion") -> np.ndarray:
  """Keyframed ``θ_ref`` through waypoints, minimum-jerk between successive ones.

  Args:
    body: gives the posture range ``[posture_low, posture_high]`` of each joint.
    waypoints: ``(W, n_joints)`` postures as fractions of each joint's posture range
      (0 = ``posture_low``, 1 = ``posture_high``), so one motion fits any body.
    times: ``(W,)`` increasing times of the waypoints, s; the posture is held before the
      first and after the last.
    n_keyframes: ``T``.
    keyframe_period: s; keyframe ``k`` is at ``(k + 1) · keyframe_period`` (the end of
      its interval, :func:`mjx_musc.sim.control.interpolate_keyframes`).
    field: the config key of the motion, named in errors.

  Returns:
    ``(T, n_joints)`` joint angles, rad (float32).

  Raises:
    ConfigError: for waypoints of the wrong length or outside ``[0, 1]``, or times that
      do not increase.
  """
  nj = len(body.spec.joint_names)
  expected = (f"{field}.waypoints: expected shape (W, {nj}), a list of W >= 1 postures with "
              f"one value per joint {list(body.spec.joint_names)} (fractions of each "
              "joint's posture range), got")
  try:
    w = np.asarray(waypoints, dtype=np.float64)
  except (TypeError, ValueError):  # ragged lists, non-numbers
    raise ConfigError(f"{expected} {waypoints!r}") from None
  t = np.asarray(times, dtype=np.float64)
  if w.ndim != 2 or w.shape[1] != nj or w.shape[0] < 1:
    raise ConfigError(f"{expected} shape {w.shape}")
  if t.shape != (w.shape[0],):
    raise ConfigError(f"{field}.times: expected {w.shape[0]} times (one per waypoint), got "
                      f"{t.shape[0] if t.ndim else t}")
  if not np.all(np.isfinite(w)) or w.min() < 0 or w.max() > 1:
    raise ConfigError(f"{field}.waypoints: values are fractions of the posture range of "
                      f"the joints {list(body.spec.joint_names)}, in [0, 1]")
  if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
    raise ConfigError(f"{field}.times must increase, got {t.tolist()}")
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  frac = interpolate_waypoints(w, t, n_keyframes=n_keyframes, keyframe_period=keyframe_period)
  return (lo + frac * (hi - lo)).astype(np.float32)


def interpolate_waypoints(values: np.ndarray, times: np.ndarray, *, n_keyframes: int,
                          keyframe_period: float) -> np.ndarray:
  """``(T, D)`` keyframe values through waypoints ``(W, D)`` at ``times`` ``(W,)``:
  minimum-jerk between successive ones, held before the first and after the last
  (keyframe ``k`` at ``(k + 1) · keyframe_period``)."""
  w, t = np.asarray(values, np.float64), np.asarray(times, np.float64)
  tk = (np.arange(n_keyframes) + 1) * keyframe_period
  if len(t) == 1:
    return np.repeat(w, n_keyframes, axis=0)
  seg = np.clip(np.searchsorted(t, tk, side="right") - 1, 0, len(t) - 2)
  s = min_jerk((tk - t[seg]) / (t[seg + 1] - t[seg]))[:, None]
  return w[seg] + s * (w[seg + 1] - w[seg])


# ------------------------------------------------------------------------ the protocol


@struct.dataclass
class Original:
  """The original motion and its commands (paper §III-A (a)).

  Attributes:
    theta_ref: ``(T, n_joints)`` target joint angles, rad.
    l_ref: ``(T, n)`` CTRL's muscle-length commands, m (``(P, T, n)`` in a sweep: one per
      point's stiffness-control constants).
    f_ref: ``(T, n)`` CTRL's tensions, N.
    qpos0: ``(nq,)`` start posture (``θ_ref_0``, at rest).
    l0: ``(n,)`` motor-side start lengths: where stiffness control puts the motor at
      ``f = f_ref_0``, ``l_ref_0 − l_comp(f_ref_0)``, m.
  """

  theta_ref: Array
  l_ref: Array
  f_ref: Array
  qpos0: Array
  l0: Array


def retarget_commands(l_ref: Array, f_ref: Array, from_stiffness: control.StiffnessControlParams,
                      to_stiffness: control.StiffnessControlParams) -> Array:
  """CTRL's commands for other stiffness-control constants:
  ``l_ref − l_comp(f_ref; K, f_bias) + l_comp(f_ref; K', f_bias')`` (paper eq. 1), m.

  The body-side length ``h_l(θ, f_ref)`` does not depend on the controller; only the
  compensation term does. Shapes broadcast (e.g. ``(T, n)`` commands with ``(P, 1, n)``
  constants give ``(P, T, n)``).
  """
  return (l_ref - control.stiffness_compensation(f_ref, from_stiffness)
          + control.stiffness_compensation(f_ref, to_stiffness))


def plan_original(body: Body, model: BodyModel, nominal: SimParams, theta_ref: Array
                  ) -> Original:
  """CTRL of every keyframe of ``θ_ref`` ``(T, n_joints)`` (paper eq. 2).

  ``nominal`` gives the robot's stiffness-control constants; with a leading axis of sweep
  points (leaves ``(P, n)``) ``l_ref`` is ``(P, T, n)`` (``f_ref`` and the motor start
  ``l0 = h_l(θ_ref_0, f_ref_0)`` come from the body model alone).
  """
  theta_ref = jnp.asarray(theta_ref, jnp.float32)
  sol = model.ctrl(theta_ref)
  k = nominal.stiffness
  if jnp.ndim(k.stiffness) == 2:
    k = jax.tree.map(lambda x: x[:, None, :], k)  # (P, 1, n) over keyframes
  l_ref = retarget_commands(sol.l_ref, sol.f_ref, model.stiffness, k)
  # Where stiffness control puts the motor at f = f_ref_0: l_ref_0 − l_comp(f_ref_0).
  l0 = sol.l_ref[0] - control.stiffness_compensation(sol.f_ref[0], model.stiffness)
  return Original(theta_ref=theta_ref, l_ref=l_ref, f_ref=sol.f_ref,
                  qpos0=scenarios.full_qpos(body, theta_ref[0]), l0=l0)


def silent(pushes: human.PushProfile, batch: int) -> human.PushProfile:
  """``batch`` pushes that apply no force, with the tree shapes of ``pushes`` (so the
  force-free rollouts run through the teaching's compiled program)."""
  one = jax.tree.map(lambda x: jnp.zeros_like(x[0]), pushes)
  one = one.replace(duration=jnp.ones_like(one.duration))
  return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), one)


def motion_scenarios(original: Original, commands: Array, keys: Array,
                     pushes: human.PushProfile) -> simulate.Scenario:
  """Scenarios that start at rest at the original's start and follow ``commands``.

  Args:
    original: the start state (``qpos0``, ``l0``).
    commands: ``(B, T, n)`` keyframed muscle-length commands, m.
    keys: ``(B, 2)`` load-cell noise keys.
    pushes: batched pushes of the simulated human (:func:`silent` for none).
  """
  batch, n_kf = commands.shape[0], commands.shape[1]
  rows = jnp.arange(batch)
  return simulate.Scenario(
      qpos0=jnp.broadcast_to(original.qpos0, (batch,) + original.qpos0.shape),
      l0=jnp.broadcast_to(original.l0, (batch,) + original.l0.shape),
      commands=jnp.asarray(commands, jnp.float32), push=pushes,
      hand=jax.vmap(lambda _: human.no_hand(n_kf))(rows), key=keys,
      delta_l_e0=jnp.zeros((batch,) + original.l0.shape, jnp.float32))


def with_limiter(params: SimParams, enabled: Array) -> SimParams:
  """Batched parameters ``(B, ...)`` with the tension limiter on (1) or off (0) per row.

  ``params`` is one parameter set (broadcast to every row) or already batched ``(B, ...)``.
  """
  batch = int(enabled.shape[0])
  if jnp.ndim(params.force_scale) == 0:
    params = broadcast_params(params, batch)
  on = jnp.broadcast_to(jnp.asarray(enabled, jnp.float32)[:, None],
                        params.limiter.enabled.shape)
  return params.replace(limiter=params.limiter.replace(enabled=on))


def point_rows(points: Any, repeats: int) -> Any:
  """Each sweep point's leaves ``(P, ...)`` repeated for ``repeats`` consecutive rows:
  ``(P · repeats, ...)`` (rows ordered point-major)."""
  return jax.tree.map(lambda x: jnp.repeat(jnp.asarray(x), repeats, axis=0), points)


def teaching_keys(key: Array, n_teachings: int, n_limiter: int) -> Array:
  """``(L, N, 2)`` load-cell noise keys: teaching ``i`` under limiter setting ``j`` draws
  ``fold_in(split(key, N)[i], j)``, so teaching ``i`` is the same whatever ``N`` is
  (a run with more teachings extends one with fewer)."""
  per = jax.random.split(key, n_teachings)
  return jax.vmap(lambda j: jax.vmap(lambda k: jax.random.fold_in(k, j))(per))(
      jnp.arange(n_limiter))


# ``tendon_length`` (the hidden path lengths L(θ)) for the physics check's tendon-path
# check against C MuJoCo (mjx_musc.report.sanity.tendon_path_check).
TEACHING_SIGNALS = ("l", "f", "delta_l_e", "theta", "tension", "external_force",
                    "tendon_length")


@struct.dataclass
class Reproduction:
  """Every method's reproduction of every teaching.

  Attributes:
    commands: ``(M, B, T, n)`` the commands sent, m (``l_ref + Δl``, or CTRL of
      ``θ_est`` for THETA).
    terms: the compensation terms ``(B, T, ...)``.
    learned_fallback: ``(B, T)`` bool, the keyframes where LEARNED sent ALL-O's ``Δl``
      (its features outside the training range); ``None`` without LEARNED.
  """

  commands: Array
  terms: compensation.CompensationTerms
  learned_fallback: Array | None = None


def reproduction_commands(methods: Sequence[compensation.Method], model: BodyModel,
                          nominal: SimParams, original: Original, l_data: Array, f_data: Array,
                          delta_l_e: Array, *, muscle_mask: Array | None = None,
                          l_ref: Array | None = None,
                          terms: compensation.CompensationTerms | None = None,
                          measured_original: tuple[Array, Array] | None = None,
                          learned: learned_lib.LearnedCompensation | None = None
                          ) -> Reproduction:
  """Reproduction commands of every method from teaching data ``(B, T, n)``.

  Muscle-based methods send ``l_ref + Δl`` with ``Δl`` the sum of their terms
  (:func:`mjx_musc.protocol.compensation.all_delta_l`; ``muscle_mask`` leaves muscles out);
  THETA sends CTRL of ``θ_est = h_θ(f_data, l_data)``.

  Args:
    nominal: the robot's stiffness-control constants: one set, or one per teaching row
      (leaves ``(B, n)``, a sweep).
    l_ref: the original commands of each row ``(B, T, n)`` (default ``original.l_ref``).
    terms: the compensation terms of this teaching data, if computed already (e.g. by a
      call with another ``muscle_mask``); computed here otherwise.
    measured_original: ``(f_orig, Δl_e,orig)``, each ``(B, T, n)``: the load cells and
      limiter state of each row's original motion played without force — the reference of
      the ``-O`` methods and of LEARNED's features (required when ``methods`` has any).
    learned: the compensation network of ``LEARNED`` (required when it is in ``methods``).
  """
  stiffness = nominal.stiffness
  if terms is None:
    terms = _terms(model, stiffness, l_data, f_data, original.f_ref, delta_l_e)
  terms_orig = terms_taught = sol = learned_dl = fell_back = None
  if any(m.reference in ("orig", "learned") for m in methods) and measured_original is not None:
    terms_orig = _original_relative_terms(model, stiffness, l_data, f_data, delta_l_e,
                                          measured_original)
  if any(m.joint_based or m.reference == "taught" for m in methods):
    theta_est = terms.theta_est  # CTRL of θ_est: THETA's commands, the -T methods' f_T
    sol = model.ctrl(theta_est.reshape(-1, theta_est.shape[-1]))
  if any(m.reference == "taught" for m in methods):
    terms_taught = _terms(model, stiffness, l_data, f_data, sol.f_ref.reshape(l_data.shape),
                          delta_l_e)
  if any(m.reference == "learned" for m in methods) and learned is not None:
    if terms_orig is None:
      raise ConfigError("LEARNED needs the measured unpushed original (its features), which "
                        "this protocol does not pass to the compensation")
    learned_dl, fell_back = learned_delta_l_and_fallback(learned, terms, terms_orig,
                                                         original.theta_ref)
  delta = compensation.all_delta_l(methods, terms, muscle_mask, terms_orig,
                                   terms_taught, learned_dl)  # (M, B, T, n)
  commands = (original.l_ref if l_ref is None else l_ref) + delta
  if any(m.joint_based for m in methods):
    if jnp.ndim(stiffness.stiffness) == 2:
      stiffness = jax.tree.map(lambda x: x[:, None, :], stiffness)  # (B, 1, n)
    theta_cmd = retarget_commands(sol.l_ref.reshape(l_data.shape),
                                  sol.f_ref.reshape(l_data.shape), model.stiffness, stiffness)
    joint = jnp.asarray([m.joint_based for m in methods])[:, None, None, None]
    commands = jnp.where(joint, theta_cmd[None], commands)
  return Reproduction(commands=commands, terms=terms, learned_fallback=fell_back)


@jax.jit
def _terms_jit(model: BodyModel, stiffness, l_data, f_data, f_ref, delta_l_e):
  return compensation.compensation_terms(model.h_l, model.est_sequence, stiffness, l_data=l_data,
                                         f_data=f_data, f_ref=f_ref, delta_l_e=delta_l_e)


def _original_relative_terms(model: BodyModel, stiffness, l_data, f_data, delta_l_e,
                             measured_original) -> compensation.CompensationTerms:
  """The ``-O`` terms: relative to each row's measured unpushed original ``(f_orig,
  Δl_e,orig)`` — ``f_orig`` in place of ``f_ref``, ``Δl_e,data − Δl_e,orig``."""
  f_orig, dle_orig = measured_original
  return _terms(model, stiffness, l_data, f_data, jnp.asarray(f_orig),
                jnp.asarray(delta_l_e) - jnp.asarray(dle_orig))


def _terms(model: BodyModel, stiffness, l_data, f_data, f_ref, delta_l_e):
  # One compiled program per body-model kind and body spec (the model is traced), in
  # chunks of a fixed TERMS_CHUNK teachings whatever B (padding 8 rows to 64 costs < 1 s on
  # a CPU; a program per batch size cost a 20-30 s compile each); ``stiffness`` is one set
  # or one per teaching row ``(B, n)``.
  f32 = lambda x: jnp.asarray(x, jnp.float32)
  b = int(l_data.shape[0])
  per_row = jax.tree.map(lambda x: jnp.broadcast_to(f32(x), (b,) + jnp.shape(x)[-1:])[:, None],
                         stiffness)  # (B, 1, n): broadcasts over keyframes
  # Teaching data from C MuJoCo (host) and from MJX (device), and models whose arrays
  # came from either, share one program (committed arguments lower another module).
  model, per_row, l_data, f_data, f_ref, delta_l_e = batching.uncommitted(
      (model, per_row, f32(l_data), f32(f_data), f32(f_ref), f32(delta_l_e)))
  if f_ref.ndim == l_data.ndim:  # a reference per row (the -O methods' f_orig): chunked too
    fn = lambda k, l, f, e, r: _terms_jit(model, k, l, f, r, e)
    return batching.map_chunks(fn, per_row, l_data, f_data, delta_l_e, f_ref,
                               chunk=TERMS_CHUNK)
  fn = lambda k, l, f, e: _terms_jit(model, k, l, f, f_ref, e)
  return batching.map_chunks(fn, per_row, l_data, f_data, delta_l_e, chunk=TERMS_CHUNK)


@jax.jit
def _learned_jit(lc: learned_lib.LearnedCompensation, terms, terms_orig, theta_ref):
  return learned_lib.delta_l_and_fallback(lc, terms, terms_orig, theta_ref)


def learned_delta_l_and_fallback(lc: learned_lib.LearnedCompensation,
                                 terms: compensation.CompensationTerms,
                                 terms_orig: compensation.CompensationTerms, theta_ref: Array
                                 ) -> tuple[Array, Array]:
  """LEARNED's ``Δl`` ``(B, T, n)`` of ``B`` teachings and the keyframes ``(B, T)`` where it
  fell back to ALL-O (:func:`mjx_musc.protocol.learned.delta_l_and_fallback`), in chunks
  of ``TERMS_CHUNK`` rows: one compiled program whatever ``B``."""
  lc, theta_ref = batching.uncommitted((lc, jnp.asarray(theta_ref, jnp.float32)))
  fn = lambda t, o: _learned_jit(lc, t, o, theta_ref)
  return batching.map_chunks(fn, *batching.uncommitted((terms, terms_orig)), chunk=TERMS_CHUNK)


def learned_delta_l(lc: learned_lib.LearnedCompensation,
                    terms: compensation.CompensationTerms,
                    terms_orig: compensation.CompensationTerms, theta_ref: Array) -> Array:
  """LEARNED's ``Δl`` ``(B, T, n)`` (:func:`learned_delta_l_and_fallback`)."""
  return learned_delta_l_and_fallback(lc, terms, terms_orig, theta_ref)[0]


def teaching_batch(original: Original, points: SimParams, pushes: human.PushProfile,
                   limiter_enabled: np.ndarray, key: Array, key_original: Array
                   ) -> tuple[SimParams, simulate.Scenario]:
  """Parameters and scenarios of every teaching rollout, then the force-free originals.

  Rows: ``(point, limiter, teaching)`` — the same ``N`` pushes under every limiter
  setting and point, noise of :func:`teaching_keys` — followed by one rollout of the
  original motion without force per ``(point, limiter)``. Commands are ``l_ref``.

  Args:
    original: the original motion (``l_ref`` per point, ``(P, T, n)``).
    points: simulated hardware per point, leaves ``(P, ...)``.
    pushes: ``N`` pushes.
    limiter_enabled: ``(L,)`` 0/1.
    key: noise key of the teachings.
    key_original: noise key of the originals.

  Returns:
    ``(params, scenarios)`` with ``P · L · (N + 1)`` rows.
  """
  n_pt, n_teach = int(np.shape(points.force_scale)[0]), int(np.shape(pushes.start)[0])
  lim = np.asarray(limiter_enabled, np.float32)
  n_lim = lim.shape[0]
  per_point = n_lim * n_teach
  tile = lambda x, n: jnp.tile(x, (n,) + (1,) * (jnp.ndim(x) - 1))
  push = jax.tree.map(lambda a, b: jnp.concatenate([a, b]),
                      jax.tree.map(lambda x: tile(x, n_pt * n_lim), pushes),
                      silent(pushes, n_pt * n_lim))
  cat = lambda a, b: jax.tree.map(lambda x, y: jnp.concatenate([x, y]), a, b)
  commands = cat(point_rows(original.l_ref, per_point), point_rows(original.l_ref, n_lim))
  keys = jnp.concatenate([tile(teaching_keys(key, n_teach, n_lim).reshape(per_point, -1), n_pt),
                          tile(jax.random.split(key_original, n_lim), n_pt)])
  on = np.concatenate([np.tile(np.repeat(lim, n_teach), n_pt), np.tile(lim, n_pt)])
  params = cat(point_rows(points, per_point), point_rows(points, n_lim))
  return (with_limiter(params, jnp.asarray(on)), motion_scenarios(original, commands, keys, push))


def teaching_row_originals(original_rows: np.ndarray, n_teachings: int) -> np.ndarray:
  """Each teaching row's own force-free original, in :func:`teaching_batch`'s row order.

  Args:
    original_rows: ``(P · L, ...)`` a signal of the originals (rows ``(point, limiter)``).
    n_teachings: ``N``.

  Returns:
    ``(P · L · N, ...)``: rows ``(point, limiter, teaching)``, the teaching's own point and
    limiter setting (the ``-O`` methods' reference).
  """
  return np.repeat(np.asarray(original_rows), n_teachings, axis=0)


def replay_rows(original: Original, params: SimParams, pushes: human.PushProfile,
                n_limiter: int, n_teachings: int, key: Array
                ) -> tuple[SimParams, simulate.Scenario]:
  """The reproduction rows of the first ``K`` teachings of each limiter setting of a
  :func:`teach_and_reproduce` run, commanding ``l_ref``: what the ORACLE and LEARNED's
  training add their ``Δl`` to (same load-cell noise draws as the methods' reproductions).

  Args:
    original: the run's original motion (one point).
    params: the run's simulated hardware (one point).
    pushes: the run's pushes (their tree shapes).
    n_limiter: ``L``.
    n_teachings: ``K``.
    key: the run's noise key (``teach_and_reproduce``'s ``key``).

  Returns:
    ``(params, scenarios)`` with ``L · K`` rows ``(limiter, teaching)``.
  """
  points = jax.tree.map(lambda x: jnp.asarray(x)[None], params)
  push_k = jax.tree.map(lambda x: x[:n_teachings], pushes)
  l_ref = np.asarray(original.l_ref)
  base = np.broadcast_to(l_ref, (1, n_limiter * n_teachings) + l_ref.shape).astype(np.float32)
  _, _, k_rep = jax.random.split(key, 3)  # as sweep_teach_and_reproduce
  return reproduction_batch(original, points, base, push_k, n_limiter, k_rep)


def measured_original_terms(model: BodyModel, nominal: SimParams, result: TeachingResult,
                            n_teachings: int | None = None) -> compensation.CompensationTerms:
  """The ``-O`` terms (relative to each teaching's own measured unpushed original) of the
  first ``K`` teachings of a :func:`teach_and_reproduce` result, rows ``(limiter,
  teaching)``: leaves ``(L · K, T, ...)``."""
  n_lim, n_teach = np.shape(result.theta_rep)[:2]
  k = n_teach if n_teachings is None else int(n_teachings)
  flat = lambda x: jnp.asarray(np.asarray(x)[:, :k].reshape((n_lim * k,) + np.shape(x)[2:]))
  measured = tuple(teaching_row_originals(result.original_sensed[s], k)
                   for s in ("f", "delta_l_e"))
  return _original_relative_terms(model, nominal.stiffness, flat(result.teaching["l"]),
                                  flat(result.teaching["f"]),
                                  flat(result.teaching["delta_l_e"]), measured)


def reproduction_batch(original: Original, points: SimParams, commands: np.ndarray,
                       pushes: human.PushProfile, n_limiter: int, key: Array
                       ) -> tuple[SimParams, simulate.Scenario]:
  """Parameters and scenarios of every reproduction: no external force, the limiter off.

  Args:
    original: the original motion (its start).
    points: simulated hardware per point, leaves ``(P, ...)``.
    commands: ``(M, P · L · N, T, n)`` every method's commands per teaching row.
    pushes: the teachings' pushes (only their tree shapes are used).
    n_limiter: ``L``.
    key: noise key of the reproductions: every method's reproduction of a teaching
      draws the same load-cell noise (paired), at every point.

  Returns:
    ``(params, scenarios)`` with rows ``(point, limiter, teaching, method)``.
  """
  n_meth, n_rows = int(commands.shape[0]), int(commands.shape[1])
  n_pt, n_teach = int(np.shape(points.force_scale)[0]), int(np.shape(pushes.start)[0])
  per_point = n_limiter * n_teach
  rows = n_rows * n_meth
  cmd = np.moveaxis(np.asarray(commands), 0, 1).reshape((rows,) + commands.shape[2:])
  keys = jnp.tile(jnp.repeat(teaching_keys(key, n_teach, n_limiter).reshape(per_point, -1),
                             n_meth, axis=0), (n_pt, 1))
  params = with_limiter(point_rows(points, per_point * n_meth), jnp.zeros(rows))
  return params, motion_scenarios(original, cmd, keys, silent(pushes, rows))


@struct.dataclass
class TeachingResult:
  """Everything measured in :func:`teach_and_reproduce` (host NumPy arrays).

  Leading axes: ``L`` limiter settings, ``N`` teachings, ``M`` methods, ``T`` keyframes;
  :func:`sweep_teach_and_reproduce` puts an axis ``P`` of sweep points before them
  (and ``original.l_ref`` is then ``(P, T, n)``).

  Attributes:
    original: the original motion and its commands.
    limiter_enabled: ``(L,)`` 0/1.
    teaching: ``{signal: (L, N, T, ...)}`` of :data:`TEACHING_SIGNALS` (``l`` =
      ``l_data``, ``f`` = ``f_data``, ``theta`` = ``θ_data``).
    original_theta: ``(L, T, n_joints)`` the original motion without force (teaching
      commands, the limiter setting of ``L``), rad.
    original_tension: ``(L, T, n)`` its true tensions, N.
    original_sensed: ``{"f", "delta_l_e"}``, each ``(L, T, n)``: what the robot measured
      in it (load cells, limiter state) — the ``-O`` methods' reference.
    original_path_length: ``(L, T, n)`` its hidden path lengths ``L(θ)``, m (the
      physics check's tendon-path check).
    terms: compensation terms, leaves ``(L, N, T, ...)``.
    theta_rep: ``(L, N, M, T, n_joints)`` reproductions, rad.
    tension_rep: ``(L, N, M, T, n)`` true tensions in reproduction, N.
    error: ``E``, per joint and series, leaves ``(L, N, M, ...)``, degrees.
    seconds: wall time per stage.
    learned_fallback: ``(L, N, T)`` bool, where LEARNED fell back to ALL-O (``None``
      without LEARNED).
  """

  original: Original
  limiter_enabled: np.ndarray
  teaching: dict[str, np.ndarray]
  original_theta: np.ndarray
  original_tension: np.ndarray
  original_sensed: dict[str, np.ndarray]
  terms: compensation.CompensationTerms
  theta_rep: np.ndarray
  tension_rep: np.ndarray
  error: compensation.ReproductionError
  seconds: dict[str, float]
  original_path_length: np.ndarray | None = None
  learned_fallback: np.ndarray | None = None


def teach_and_reproduce(
    body: Body, params: SimParams, nominal: SimParams, model: BodyModel, theta_ref: Array,
    pushes: human.PushProfile, methods: Sequence[compensation.Method], *,
    limiter_enabled: Sequence[bool] = (False, True), key: Array,
    spec: simulate.RolloutSpec, chunk: int = 4096, muscle_mask: Array | None = None,
    devices: Sequence[jax.Device] | None = None, time_chunk: int | None = None,
    say: Callable[[str], None] | None = None, backend: str = "mjx",
    learned: learned_lib.LearnedCompensation | None = None,
    check_original: Callable[[Original], None] | None = None) -> TeachingResult:
  """The whole protocol for ``N`` teachings × limiter settings × methods.

  Args:
    body: the simulated body (ground truth).
    params: the simulated hardware (realism knobs as configured; the limiter constants,
      ``f_max`` included, come from here).
    nominal: the robot's nominal parameters (stiffness-control constants ``K``, ``f_bias``).
    model: the robot's body model.
    theta_ref: ``(T, n_joints)`` original motion, rad.
    pushes: ``N`` batched pushes of the simulated human (one per teaching; the same
      pushes are taught with the limiter off and on).
    methods: the compensation methods.
    limiter_enabled: the limiter settings of the teachings (reproductions run with the
      limiter off).
    key: PRNG key of the load-cell noise (teaching and reproduction draw independently;
      :func:`teaching_keys`).
    spec: static rollout settings (``n_keyframes`` = ``T``).
    chunk: rollouts per compiled call.
    muscle_mask: ``(n,)`` muscles compensated (1) or left out (0).
    devices: devices the rollouts are sharded over (``None``: all local devices).
    time_chunk: keyframes per rollout segment (``None``: the whole horizon at once;
      :func:`mjx_musc.sim.simulate.batch_rollout_chunks`): device memory independent of ``T``.
    say: progress printer.
    backend: the rollouts' engine, ``"mjx"`` or ``"c"`` (:mod:`mjx_musc.sim.rollouts`).
    learned: the compensation network, when ``methods`` has ``LEARNED``.
    check_original: called with the planned original (CTRL of ``θ_ref``) before any
      rollout; raising stops the protocol there (e.g. the check of
      :func:`mjx_musc.protocol.limiter_check.limiter_engagement`:
      a limiter the original motion itself engages).

  Returns:
    The :class:`TeachingResult`.
  """
  one = lambda p: jax.tree.map(lambda x: jnp.asarray(x)[None], p)
  res = sweep_teach_and_reproduce(
      body, one(params), one(nominal), model, theta_ref, pushes, methods,
      limiter_enabled=limiter_enabled, key=key, spec=spec, chunk=chunk,
      muscle_mask=muscle_mask, devices=devices, time_chunk=time_chunk, say=say,
      backend=backend, learned=learned, check_original=check_original)
  first = lambda tree: jax.tree.map(lambda x: x[0], tree)
  return res.replace(original=res.original.replace(l_ref=res.original.l_ref[0]),
                     teaching=first(res.teaching), original_theta=res.original_theta[0],
                     original_tension=res.original_tension[0],
                     original_sensed=first(res.original_sensed),
                     original_path_length=res.original_path_length[0],
                     terms=first(res.terms), theta_rep=res.theta_rep[0],
                     tension_rep=res.tension_rep[0], error=first(res.error),
                     learned_fallback=(None if res.learned_fallback is None
                                       else res.learned_fallback[0]))


def sweep_teach_and_reproduce(
    body: Body, points: SimParams, nominal_points: SimParams, model: BodyModel,
    theta_ref: Array, pushes: human.PushProfile, methods: Sequence[compensation.Method], *,
    limiter_enabled: Sequence[bool] = (False, True), key: Array,
    spec: simulate.RolloutSpec, chunk: int = 4096, muscle_mask: Array | None = None,
    devices: Sequence[jax.Device] | None = None, time_chunk: int | None = None,
    say: Callable[[str], None] | None = None, backend: str = "mjx",
    learned: learned_lib.LearnedCompensation | None = None,
    check_original: Callable[[Original], None] | None = None) -> TeachingResult:
  """:func:`teach_and_reproduce` at ``P`` parameter points in one batch.

  Every point replays the same original motion with the same ``N`` pushes and the same
  load-cell noise draws (common random numbers: differences between points are the
  parameters' effect); only the parameters differ. All rollouts of all points go through
  one compiled rollout program (fixed ``chunk``), the compensation terms through one
  compiled program, so a sweep over any number of points of traced parameters compiles
  what a single run compiles.

  Args:
    points: the simulated hardware per point, leaves ``(P, ...)``.
    nominal_points: the robot's controller constants per point (``K``, ``f_bias``
      enter the compensation ``Δl_s`` and the motor's start), leaves ``(P, ...)``.
    Others as :func:`teach_and_reproduce`.

  Returns:
    A :class:`TeachingResult` whose arrays lead with ``P``.
  """
  say = say or (lambda _: None)
  seconds: dict[str, float] = {}
  n_pt = int(np.shape(points.force_scale)[0])
  n_teach = int(np.shape(pushes.start)[0])
  n_lim, n_meth = len(limiter_enabled), len(methods)
  lim = np.asarray(limiter_enabled, np.float32)
  if spec.n_keyframes != np.shape(theta_ref)[0]:
    raise ConfigError(f"theta_ref has {np.shape(theta_ref)[0]} keyframes, spec "
                      f"{spec.n_keyframes}")
  if int(np.shape(nominal_points.force_scale)[0]) != n_pt:
    raise ConfigError(f"nominal_points has {np.shape(nominal_points.force_scale)[0]} points, "
                      f"points {n_pt}")
  # One chunk size for every rollout batch: one compiled program.
  chunk = int(max(1, min(chunk, n_pt * n_lim * (n_teach + 1))))
  k_orig, k_teach, k_rep = jax.random.split(key, 3)
  progress = lambda what: (lambda done, total: say(f"      {what}: {done}/{total} rollouts"))

  t0 = time.perf_counter()
  original = jax.device_get(plan_original(body, model, nominal_points, theta_ref))
  seconds["original"] = time.perf_counter() - t0
  if check_original is not None:
    check_original(original)

  t0 = time.perf_counter()
  per_point = n_lim * n_teach
  row_params, row_scen = teaching_batch(original, points, pushes, lim, k_teach, k_orig)
  out = rollouts.batch_rollout_chunks(
      body, row_params, row_scen, spec, chunk=chunk, keep=TEACHING_SIGNALS, devices=devices,
      time_chunk=time_chunk, callback=progress("original and teaching"), backend=backend)
  teach = {k: v[:n_pt * per_point] for k, v in out.items()}
  orig = {k: v[n_pt * per_point:] for k, v in out.items()}
  seconds["teaching"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  # Each teaching row's own original (same point and limiter setting), for the -O methods.
  measured = tuple(teaching_row_originals(orig[k], n_teach) for k in ("f", "delta_l_e"))
  rep = reproduction_commands(methods, model, point_rows(nominal_points, per_point), original,
                              jnp.asarray(teach["l"]), jnp.asarray(teach["f"]),
                              jnp.asarray(teach["delta_l_e"]), muscle_mask=muscle_mask,
                              l_ref=point_rows(original.l_ref, per_point),
                              measured_original=measured, learned=learned)
  commands = jax.device_get(rep.commands)  # (M, P·L·N, T, n)
  terms = jax.device_get(rep.terms)
  fell_back = None if rep.learned_fallback is None else np.asarray(rep.learned_fallback)
  seconds["compensation"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  row_params, row_scen = reproduction_batch(original, points, commands, pushes, n_lim, k_rep)
  out = rollouts.batch_rollout_chunks(
      # The teachings' program (same signals computed), so one rollout program serves all.
      body, row_params, row_scen, spec, chunk=chunk, keep=TEACHING_SIGNALS,
      outputs=("theta", "tension"), devices=devices, time_chunk=time_chunk,
      callback=progress("reproduction"), backend=backend)
  seconds["reproduction"] = time.perf_counter() - t0

  shape = lambda x, *lead: x.reshape(lead + x.shape[1:])
  theta_data = shape(teach["theta"], n_pt, n_lim, n_teach)
  theta_rep = shape(out["theta"], n_pt, n_lim, n_teach, n_meth)
  error = jax.device_get(compensation.reproduction_error(theta_data[:, :, :, None], theta_rep))
  return TeachingResult(
      original=original, limiter_enabled=lim,
      teaching={k: shape(v, n_pt, n_lim, n_teach) for k, v in teach.items()},
      original_theta=shape(orig["theta"], n_pt, n_lim),
      original_tension=shape(orig["tension"], n_pt, n_lim),
      original_sensed={k: shape(orig[k], n_pt, n_lim) for k in ("f", "delta_l_e")},
      original_path_length=shape(orig["tendon_length"], n_pt, n_lim),
      terms=jax.tree.map(lambda x: shape(np.asarray(x), n_pt, n_lim, n_teach), terms),
      theta_rep=theta_rep, tension_rep=shape(out["tension"], n_pt, n_lim, n_teach, n_meth),
      error=jax.tree.map(np.asarray, error), seconds=seconds,
      learned_fallback=None if fell_back is None else shape(fell_back, n_pt, n_lim, n_teach))
