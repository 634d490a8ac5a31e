"""Low-level muscle control, run every control period (paper: 8 ms).

* Muscle stiffness control (paper eq. 1): ``l_comp(f) = −(f − f_bias)/K``. The motor
  target is ``l_cmd − l_comp(f_measured)``, so at ``f = f_ref`` the motor sits at
  ``h_l(θ_ref, f_ref)`` when ``l_cmd = h_l(θ_ref, f_ref) + l_comp(f_ref)`` (eq. 2).
* Muscle tension limiter (paper eq. 3), with state ``Δl_e`` per muscle.
* Linear interpolation of keyframed commands (one keyframe every 0.2 s).

All lengths are in metres and tensions in newtons; the paper's limiter constants
(mm/N) are converted by :func:`paper_limiter_params`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

Array = jax.Array

MM = 1e-3  # metres per millimetre


@struct.dataclass
class StiffnessControlParams:
  """Muscle stiffness control constants, shape ``(n_muscles,)`` each.

  Attributes:
    stiffness: ``K``, N/m (paper eq. 1).
    f_bias: ``f_bias``, N.
  """

  stiffness: Array
  f_bias: Array


@struct.dataclass
class LimiterParams:
  """Muscle tension limiter constants (paper eq. 3), shape ``(n_muscles,)`` each.

  Attributes:
    f_max: threshold ``f_max`` (``f_thre`` in the paper), N.
    c_minus: ``C_minus``, m/N (paper 0.001 mm/N).
    c_plus: ``C_plus``, m/N (paper 0.003 mm/N).
    c_gain: ``C_gain``, m/N (paper 2.0 mm/N).
    enabled: 1.0 runs the limiter, 0.0 holds ``Δl_e`` at 0. A traced float so that
      limiter on and off run in one compiled, vmapped program.
  """

  f_max: Array
  c_minus: Array
  c_plus: Array
  c_gain: Array
  enabled: Array


def paper_limiter_params(
    n_muscles: int, *, f_max: float = 100.0, enabled: bool = True
) -> LimiterParams:
  """The paper's limiter constants, converted from mm/N to m/N."""
  full = lambda v: jnp.full((n_muscles,), v, dtype=jnp.float32)
  return LimiterParams(
      f_max=full(f_max),
      c_minus=full(0.001 * MM),
      c_plus=full(0.003 * MM),
      c_gain=full(2.0 * MM),
      enabled=full(1.0 if enabled else 0.0),
  )


def stiffness_compensation(f: Array, p: StiffnessControlParams) -> Array:
  """Muscle stiffness control term ``l_comp(f) = −(f − f_bias)/K`` (paper eq. 1), m."""
  return -(f - p.f_bias) / p.stiffness


def tension_limiter(delta_l_e: Array, f: Array, p: LimiterParams) -> Array:
  """One step of the muscle tension limiter (paper eq. 3).

  With ``d = |f − f_max|``::

    f > f_max:  Δl_e ← Δl_e + min(C_gain·d − Δl_e, C_plus·d)
    otherwise:  Δl_e ← Δl_e + max(−Δl_e, −C_minus·d)

  so ``Δl_e`` grows by at most ``C_plus·d`` a step up to ``C_gain·d``, and decays by at
  most ``C_minus·d`` a step back to 0. Positive ``Δl_e`` relaxes (lengthens) the muscle.

  Args:
    delta_l_e: previous relaxation ``Δl_e,t−1``, m, ``(n,)``.
    f: measured tension ``f_t``, N, ``(n,)``.
    p: limiter constants; with ``enabled == 0`` the result is 0.

  Returns:
    ``Δl_e,t``, m.
  """
  d = jnp.abs(f - p.f_max)
  up = delta_l_e + jnp.minimum(p.c_gain * d - delta_l_e, p.c_plus * d)
  down = delta_l_e + jnp.maximum(-delta_l_e, -p.c_minus * d)
  return jnp.where(f > p.f_max, up, down) * p.enabled


def motor_target(
    l_cmd: Array, delta_l_e: Array, f: Array, p: StiffnessControlParams
) -> Array:
  """Motor servo target ``l_cmd + Δl_e − l_comp(f)`` sent every control period, m."""
  return l_cmd + delta_l_e - stiffness_compensation(f, p)


def interpolate_keyframes(keyframes: Array, tick: Array, ticks_per_keyframe: int) -> Array:
  """Command at control tick ``tick`` from keyframed commands.

  Keyframe ``k`` is reached at the end of interval ``k`` (tick ``(k+1)·n − 1``); within
  the interval the command moves linearly from keyframe ``k−1`` (keyframe 0 for the
  first interval, i.e. the motion starts at rest at keyframe 0).

  Args:
    keyframes: ``(T, n)`` commands, one per keyframe.
    tick: control tick index, ``0 ≤ tick < T·ticks_per_keyframe``.
    ticks_per_keyframe: control ticks per keyframe (0.2 s / 8 ms = 25), static.

  Returns:
    ``(n,)`` interpolated command.
  """
  k = tick // ticks_per_keyframe
  w = (tick % ticks_per_keyframe + 1).astype(keyframes.dtype) / ticks_per_keyframe
  prev = keyframes[jnp.maximum(k - 1, 0)]
  return prev + w * (keyframes[k] - prev)
