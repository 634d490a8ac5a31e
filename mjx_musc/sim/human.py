"""Simulated human: batched external-force generators acting at a chosen site.

Two generators, summed, both pure functions of time and state so they run inside the
physics scan without storing a per-step force array:

* :class:`PushProfile`: smooth random pushes. Push ``k`` has a window
  ``[start_k, start_k + duration_k]`` with envelope ``sin²(π τ / duration_k)``, a mean
  force ``F_k`` and band-limited wobble ``Σ_m a_km sin(2π ν_km τ + φ_km)`` (``ν ≤``
  bandwidth). The sum is clipped to ``max_force`` in norm.
* :class:`ImpedanceHand`: a hand pulling the site toward a target path,
  ``F = clip(k (p*(t) − p) − c ṗ, max_force)`` while ``start ≤ t < stop``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

Array = jax.Array


@struct.dataclass
class PushProfile:
  """Smooth random pushes for one scenario (``K`` pushes, ``M`` wobble components).

  Attributes:
    start: ``(K,)`` push start times, s.
    duration: ``(K,)`` push durations, s.
    mean_force: ``(K, 3)`` mean force of each push in world coordinates, N.
    wobble_amplitude: ``(K, M, 3)`` wobble amplitudes, N.
    wobble_frequency: ``(K, M)`` wobble frequencies, Hz.
    wobble_phase: ``(K, M, 3)`` wobble phases, rad.
    max_force: ``()`` norm limit of the total push force, N.
  """

  start: Array
  duration: Array
  mean_force: Array
  wobble_amplitude: Array
  wobble_frequency: Array
  wobble_phase: Array
  max_force: Array


@struct.dataclass
class ImpedanceHand:
  """A hand pulling a site toward a path given at keyframes.

  Attributes:
    target: ``(T, 3)`` target positions at the keyframe times ``(k+1)·keyframe_dt``;
      linearly interpolated in between (held before the first).
    stiffness: ``()`` N/m.
    damping: ``()`` N·s/m.
    max_force: ``()`` norm limit, N.
    start: ``()`` time the hand takes hold, s.
    stop: ``()`` time it lets go, s.
  """

  target: Array
  stiffness: Array
  damping: Array
  max_force: Array
  start: Array
  stop: Array


def clip_norm(v: Array, max_norm: Array) -> Array:
  """Scale ``v`` down to norm ``max_norm`` if longer (gradient-safe at 0)."""
  n = jnp.sqrt(jnp.sum(v * v) + 1e-12)
  return v * jnp.minimum(1.0, max_norm / n)


def push_force(p: PushProfile, t: Array) -> Array:
  """Total push force at time ``t``, N, ``(3,)``."""
  tau = t - p.start  # (K,)
  inside = (tau >= 0.0) & (tau <= p.duration)
  env = jnp.where(inside, jnp.sin(jnp.pi * tau / p.duration) ** 2, 0.0)
  arg = 2.0 * jnp.pi * p.wobble_frequency[..., None] * tau[:, None, None] + p.wobble_phase
  wobble = jnp.sum(p.wobble_amplitude * jnp.sin(arg), axis=1)  # (K, 3)
  force = jnp.sum(env[:, None] * (p.mean_force + wobble), axis=0)
  return clip_norm(force, p.max_force)


def interpolate_path(target: Array, t: Array, keyframe_dt: float) -> Array:
  """Target position at time ``t`` from keyframed targets ``(T, 3)``."""
  s = t / keyframe_dt - 1.0
  k = jnp.clip(jnp.floor(s), 0, target.shape[0] - 1).astype(jnp.int32)
  k1 = jnp.minimum(k + 1, target.shape[0] - 1)
  w = jnp.clip(s - k, 0.0, 1.0)
  return target[k] + w * (target[k1] - target[k])


def hand_force(h: ImpedanceHand, t: Array, pos: Array, vel: Array, keyframe_dt: float) -> Array:
  """Impedance-hand force at time ``t`` on a site at ``pos`` moving at ``vel``, N."""
  goal = interpolate_path(h.target, t, keyframe_dt)
  f = clip_norm(h.stiffness * (goal - pos) - h.damping * vel, h.max_force)
  return jnp.where((t >= h.start) & (t < h.stop), f, 0.0)


def sample_push_profile(
    key: Array,
    *,
    horizon: float,
    max_force: float,
    n_pushes: int = 2,
    duration: tuple[float, float] = (0.5, 2.0),
    bandwidth: float = 1.0,
    n_wobble: int = 3,
    wobble_fraction: float = 0.3,
) -> PushProfile:
  """Draw one random push profile (vmap over keys for a batch).

  Args:
    key: PRNG key.
    horizon: length of the motion, s; pushes start in ``[0, horizon − duration]``.
    max_force: largest force norm, N; each push's mean force has a uniformly random
      direction and a norm uniform in ``[0, max_force]``.
    n_pushes: pushes per scenario ``K`` (static).
    duration: range of push durations, s.
    bandwidth: highest wobble frequency, Hz.
    n_wobble: wobble components per push ``M`` (static).
    wobble_fraction: wobble amplitude relative to the mean force norm.

  Returns:
    A :class:`PushProfile`.
  """
  ks = jax.random.split(key, 7)
  dur = jax.random.uniform(ks[0], (n_pushes,), minval=duration[0], maxval=duration[1])
  start = jax.random.uniform(ks[1], (n_pushes,)) * jnp.maximum(horizon - dur, 0.0)
  direction = jax.random.normal(ks[2], (n_pushes, 3))
  direction = direction / jnp.linalg.norm(direction, axis=-1, keepdims=True)
  magnitude = jax.random.uniform(ks[3], (n_pushes, 1)) * max_force
  mean = direction * magnitude
  amp = jax.random.normal(ks[4], (n_pushes, n_wobble, 3)) * magnitude[..., None] * (
      wobble_fraction / jnp.sqrt(3.0 * n_wobble))
  freq = jax.random.uniform(ks[5], (n_pushes, n_wobble), minval=0.0, maxval=bandwidth)
  phase = jax.random.uniform(ks[6], (n_pushes, n_wobble, 3), maxval=2.0 * jnp.pi)
  return PushProfile(start=start, duration=dur, mean_force=mean, wobble_amplitude=amp,
                     wobble_frequency=freq, wobble_phase=phase,
                     max_force=jnp.asarray(max_force, dtype=jnp.float32))


def no_push(n_pushes: int = 1, n_wobble: int = 1) -> PushProfile:
  """A push profile that applies no force (same tree structure as a sampled one)."""
  z = jnp.zeros
  return PushProfile(start=z((n_pushes,)), duration=jnp.ones((n_pushes,)),
                     mean_force=z((n_pushes, 3)), wobble_amplitude=z((n_pushes, n_wobble, 3)),
                     wobble_frequency=z((n_pushes, n_wobble)),
                     wobble_phase=z((n_pushes, n_wobble, 3)), max_force=jnp.asarray(0.0))


def constant_push(force: Array, start: float, duration: float, n_wobble: int = 1) -> PushProfile:
  """One smooth push of mean ``force`` (3,) starting at ``start`` for ``duration`` s."""
  force = jnp.asarray(force, dtype=jnp.float32)
  z = jnp.zeros
  return PushProfile(start=jnp.array([start]), duration=jnp.array([duration]),
                     mean_force=force[None], wobble_amplitude=z((1, n_wobble, 3)),
                     wobble_frequency=z((1, n_wobble)), wobble_phase=z((1, n_wobble, 3)),
                     max_force=jnp.linalg.norm(force) + 1e-6)


def no_hand(n_keyframes: int) -> ImpedanceHand:
  """An impedance hand that never takes hold."""
  return ImpedanceHand(target=jnp.zeros((n_keyframes, 3)), stiffness=jnp.asarray(0.0),
                       damping=jnp.asarray(0.0), max_force=jnp.asarray(0.0),
                       start=jnp.asarray(jnp.inf), stop=jnp.asarray(jnp.inf))
