"""Builders of batched :class:`~mjx_musc.sim.simulate.Scenario` inputs."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc import batching
from mjx_musc.errors import ConfigError
from mjx_musc.model import body_model
from mjx_musc.sim import human, reference
from mjx_musc.sim.body import Body
from mjx_musc.sim.params import SimParams
from mjx_musc.sim.simulate import Scenario

#: Keys per call of the push sampler (:func:`sample_pushes`).
PUSH_CHUNK = 64

Array = jax.Array


def random_postures(key: Array, body: Body, batch: int) -> Array:
  """``(batch, n_joints)`` postures uniform in the body's reachable posture range, rad."""
  lo = jnp.asarray(body.spec.posture_low)
  hi = jnp.asarray(body.spec.posture_high)
  return lo + (hi - lo) * jax.random.uniform(key, (batch, lo.shape[0]))


def full_qpos(body: Body, theta: Array) -> Array:
  """``(nq,)`` qpos from joint angles (other coordinates at the model's qpos0)."""
  q0 = jnp.asarray(body.mjx_model.qpos0, dtype=jnp.float32)  # traced under jit
  return q0.at[np.asarray(body.spec.qpos_adr)].set(theta)


@jax.jit
def _full_qpos_rows(body: Body, thetas: Array) -> Array:
  """``(B, nq)`` :func:`full_qpos` of ``(B, n_joints)`` joint angles (one program per body
  spec: the body is an argument, not a closed-over constant)."""
  return jax.vmap(lambda th: full_qpos(body, th))(thetas)


def posture_commands(body: Body, params: SimParams, theta: Array, *,
                     f_min: float | Array = 20.0) -> tuple[Array, Array, Array]:
  """Exact-model CTRL for one posture: ``(l_cmd, l0, f_ref)``.

  ``l_cmd = h_l(θ, f_ref) + l_comp(f_ref)`` and the motor starts where stiffness control
  puts it at ``f = f_ref``: ``l0 = h_l(θ, f_ref)``.
  """
  h_l = body_model.analytic_h_l(body, params)
  l_cmd, f_ref = body_model.ctrl(body, params, h_l, theta, f_min=f_min)
  return l_cmd, h_l(theta, f_ref), f_ref


@jax.jit
def _posture_commands_chunk(body: Body, params: SimParams, thetas: Array, f_mins: Array
                            ) -> tuple[Array, Array, Array]:
  return jax.vmap(lambda th, fm: posture_commands(body, params, th, f_min=fm))(thetas, f_mins)


def batch_posture_commands(body: Body, params: SimParams, thetas: Array,
                           f_min: float | Array = 20.0, *, backend: str = "mjx"
                           ) -> tuple[Array, Array, Array]:
  """:func:`posture_commands` for a batch ``(B, n_joints)``: ``(l_cmd, l0, f_ref)``.

  ``f_min`` is a scalar or a ``(B,)`` array (a co-contraction level per posture); it is
  traced, and so is the body's MJX model (its spec is static): one compiled program per
  body spec, run in chunks of :data:`mjx_musc.batching.CHUNK` postures, serves every
  batch size and level.

  With ``backend="c"`` the same commands come from C MuJoCo and NumPy in float64
  (:func:`mjx_musc.sim.reference.exact_posture_commands`, float32 NumPy arrays out),
  with no XLA compile. They equal MJX's within 1.2e-5 m (l) and 0.03 N (f_ref) at
  99.9 % of 4 608 random postures (a one-off comparison on 2026-12-18;
  ``tests/test_reference.py`` holds 64 postures to looser bounds); at the rest (1 of those 4 608) the fixed-iteration
  tension solve had not converged along the tensions that leave τ balanced, which
  15 muscles for 5 joints leave free, so the two rounding paths ended at different,
  equally balancing tensions (up to 70 N apart) — a property of CTRL, not of either
  engine.

  Raises:
    ConfigError: for a ``backend`` other than ``"mjx"`` and ``"c"``.
  """
  if backend not in ("mjx", "c"):
    raise ConfigError(f"backend: {backend!r} is not 'mjx' or 'c' (resolve 'auto' with "
                      "mjx_musc.sim.rollouts.resolve_backend)")
  if backend == "c":
    f_mins = np.broadcast_to(np.asarray(f_min, np.float64), np.shape(thetas)[:1])
    out = reference.exact_posture_commands(body, params, np.asarray(thetas), f_mins)
    return tuple(x.astype(np.float32) for x in out)  # type: ignore[return-value]
  thetas = jnp.asarray(thetas, jnp.float32)
  f_mins = jnp.broadcast_to(jnp.asarray(f_min, jnp.float32), thetas.shape[:1])
  # One program wherever the postures and the body's arrays come from (host or device).
  body, params, thetas, f_mins = batching.uncommitted((body, params, thetas, f_mins))
  return batching.map_chunks(lambda th, fm: _posture_commands_chunk(body, params, th, fm),
                             thetas, f_mins)


def hold_scenarios(
    body: Body, params: SimParams, thetas: Array, n_keyframes: int, *,
    pushes: human.PushProfile | None = None, seed: int = 0, f_min: float = 20.0,
    backend: str = "mjx",
) -> Scenario:
  """Batched scenarios holding each posture of ``thetas`` ``(B, n_joints)``.

  The commands are constant (exact-model CTRL of the posture), the arm starts at rest
  there, and ``pushes`` (batched, or ``None`` for no external force) act at the force
  site. ``params`` is unbatched (its stiffness-control constants make the commands).
  ``backend`` computes the commands (:func:`batch_posture_commands`: ``"c"`` compiles
  nothing, for runs that step C MuJoCo).
  """
  batch = thetas.shape[0]
  l_cmd, l0, _ = batch_posture_commands(body, params, thetas, f_min, backend=backend)
  if pushes is None:
    pushes = jax.vmap(lambda _: human.no_push())(jnp.arange(batch))
  return Scenario(
      qpos0=_full_qpos_rows(body, thetas),
      l0=l0,
      commands=jnp.repeat(l_cmd[:, None, :], n_keyframes, axis=1),
      push=pushes,
      hand=jax.vmap(lambda _: human.no_hand(n_keyframes))(jnp.arange(batch)),
      key=jax.random.split(jax.random.PRNGKey(seed), batch),
      delta_l_e0=jnp.zeros_like(l0),
  )


def random_push_scenarios(
    key: Array, body: Body, params: SimParams, batch: int, n_keyframes: int, *,
    max_force: float = 50.0, n_pushes: int = 2, duration: tuple[float, float] = (0.5, 2.0),
    bandwidth: float = 1.0, f_min: float = 20.0, keyframe_period: float = 0.2,
    backend: str = "mjx",
) -> Scenario:
  """Random reachable postures held while random smooth pushes act on the force site
  (``backend``: where the posture commands are computed, :func:`hold_scenarios`)."""
  k_post, k_push, k_noise = jax.random.split(key, 3)
  thetas = random_postures(k_post, body, batch)
  pushes = sample_pushes(jax.random.split(k_push, batch), n_keyframes * keyframe_period,
                         max_force, n_pushes=n_pushes, duration=tuple(map(float, duration)),
                         bandwidth=float(bandwidth))
  scen = hold_scenarios(body, params, thetas, n_keyframes, pushes=pushes, f_min=f_min,
                        backend=backend)
  return scen.replace(key=jax.random.split(k_noise, batch))


@functools.partial(jax.jit, static_argnames=("n_pushes",))
def _sample_pushes_chunk(keys: Array, horizon: Array, max_force: Array, duration: Array,
                         bandwidth: Array, *, n_pushes: int) -> human.PushProfile:
  return jax.vmap(lambda k, m: human.sample_push_profile(
      k, horizon=horizon, max_force=m, n_pushes=n_pushes, duration=(duration[0], duration[1]),
      bandwidth=bandwidth))(keys, max_force)


def sample_pushes(keys: Array, horizon: float | Array, max_force: float | Array, *,
                  n_pushes: int, duration: tuple[float, float], bandwidth: float
                  ) -> human.PushProfile:
  """Batched :func:`mjx_musc.sim.human.sample_push_profile`, one per key ``(B, 2)``.

  ``horizon`` (s), ``max_force`` (N; a scalar or ``(B,)``, one per scenario), ``duration``
  and ``bandwidth`` are traced and the keys go in chunks of :data:`PUSH_CHUNK`: one
  compiled program per push count ``n_pushes`` serves every batch size, force, horizon and
  duration (the threefry sampler takes seconds to compile on a CPU). Each push depends on
  its key alone, so a push is the same whatever the batch it is drawn in.
  """
  f32 = lambda x: jnp.asarray(x, jnp.float32)
  max_force = jnp.broadcast_to(f32(max_force), np.shape(keys)[:1])
  return batching.map_chunks(
      lambda k, m: _sample_pushes_chunk(k, f32(horizon), m, f32(duration), f32(bandwidth),
                                        n_pushes=n_pushes),
      keys, max_force, chunk=PUSH_CHUNK)
