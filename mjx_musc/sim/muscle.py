"""Muscle unit: a motor winding Dyneema in series with a nonlinear elastic element.

Per muscle ``i`` (docs/design.md §2): the encoder measures the motor-side length ``l_i``; the
tendon path length ``L_i(θ)`` comes from MJX (``Data.ten_length``); the elongation of the
hardware is ``e_i = L_i(θ) − l_i`` and the tension is ``f_i = g_i(e_i) ≥ 0`` (zero when
slack). All quantities are SI (m, N, s).

The elastic element is a stiffening grommet ``f = k1·u + k2·u²`` (``u`` its own stretch)
in series with linear Dyneema ``f = k_d·w``; the total elongation is ``e = u + w``. The
series combination has the closed form used by :func:`elastic_tension`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

Array = jax.Array


@struct.dataclass
class MuscleUnitParams:
  """Per-muscle hardware constants; every leaf has shape ``(n_muscles,)``.

  Attributes:
    grommet_k1: linear coefficient ``k1`` of the grommet, N/m.
    grommet_k2: quadratic (stiffening) coefficient ``k2`` of the grommet, N/m².
    dyneema_k: stiffness ``k_d`` of the Dyneema wire in series, N/m.
    damping: viscous damping of the elongation rate while taut, N·s/m.
    stiffness_scale: multiplies ``k1, k2, k_d`` (elastic-element degradation: 1 is
      the nominal element, 0.8 is 20 % softer). A realism knob, see
      :class:`mjx_musc.sim.realism.RealismParams`.
    motor_time_constant: first-order time constant of the motor position servo, s.
    motor_speed_limit: largest motor-side length rate ``|dl/dt|``, m/s.
    motor_tension_limit: tension at which the motor current limit lets the motor
      back-drive (it pays out wire instead of exceeding it), N.
  """

  grommet_k1: Array
  grommet_k2: Array
  dyneema_k: Array
  damping: Array
  stiffness_scale: Array
  motor_time_constant: Array
  motor_speed_limit: Array
  motor_tension_limit: Array


def elastic_tension(e: Array, p: MuscleUnitParams) -> Array:
  """Static tension ``g(e)`` of the series grommet + Dyneema element.

  With ``c = 1/k_d`` and the grommet stretch ``u = e − c·f``, ``f = k1·u + k2·u²`` is
  the quadratic ``A f² − B f + C = 0`` with ``A = k2 c²``, ``B = 1 + k1 c + 2 k2 c e``,
  ``C = k1 e + k2 e²``; its physical root is ``f = 2C / (B + sqrt(B² − 4AC))``
  (the cancellation-free form). ``g(e) = 0`` for ``e ≤ 0`` (slack); for ``e > 0`` it is
  strictly increasing and convex, with slope ``k1 k_d/(k1 + k_d)`` at 0 and ``→ k_d``.

  Args:
    e: elongation ``L(θ) − l``, m, any shape broadcasting with the params.
    p: muscle-unit constants.

  Returns:
    Tension, N, same shape as ``e``.
  """
  s = p.stiffness_scale
  k1, k2, kd = p.grommet_k1 * s, p.grommet_k2 * s, p.dyneema_k * s
  ep = jnp.maximum(e, 0.0)
  c = 1.0 / kd
  a = k2 * c * c
  b = 1.0 + k1 * c + 2.0 * k2 * c * ep
  cc = k1 * ep + k2 * ep * ep
  disc = jnp.maximum(b * b - 4.0 * a * cc, 0.0)
  return 2.0 * cc / (b + jnp.sqrt(disc))


def elongation_at_tension(f: Array, p: MuscleUnitParams) -> Array:
  """Inverse of :func:`elastic_tension`: ``e = g⁻¹(f)`` for ``f ≥ 0``.

  ``e = u + f/k_d`` with the grommet stretch ``u = (sqrt(k1² + 4 k2 f) − k1)/(2 k2)``,
  written as ``2f / (k1 + sqrt(k1² + 4 k2 f))`` to stay exact for small ``k2``.
  This is the hardware elongation ``−h_2(θ, f)`` of the paper's ``h_l = h_1 + h_2``.
  """
  s = p.stiffness_scale
  k1, k2, kd = p.grommet_k1 * s, p.grommet_k2 * s, p.dyneema_k * s
  fp = jnp.maximum(f, 0.0)
  u = 2.0 * fp / (k1 + jnp.sqrt(k1 * k1 + 4.0 * k2 * fp))
  return u + fp / kd


def muscle_tension(e: Array, e_rate: Array, p: MuscleUnitParams) -> Array:
  """Tension with element damping: ``f = max(g(e) + c·ė, 0)`` while taut, else 0.

  Args:
    e: elongation ``L − l``, m.
    e_rate: elongation rate ``dL/dt − dl/dt``, m/s.
    p: muscle-unit constants.

  Returns:
    Tension ``f ≥ 0``, N.
  """
  taut = e > 0.0
  f = elastic_tension(e, p) + jnp.where(taut, p.damping * e_rate, 0.0)
  return jnp.where(taut, jnp.maximum(f, 0.0), 0.0)


def motor_step(
    l: Array, target: Array, tendon_length: Array, p: MuscleUnitParams, dt: float
) -> Array:
  """Advance the motor-side length ``l`` by one physics step ``dt``.

  A first-order position servo ``dl/dt = (target − l)/τ`` integrated exactly over ``dt``,
  clipped to the speed limit; then the current (tension) limit: the motor cannot hold
  more than ``motor_tension_limit``, so it back-drives to ``l ≥ L − g⁻¹(f_limit)``.

  Args:
    l: motor-side lengths, m, ``(n,)``.
    target: servo targets, m, ``(n,)``.
    tendon_length: path lengths ``L(θ)``, m, ``(n,)``.
    p: muscle-unit constants.
    dt: physics time step, s (static).

  Returns:
    New motor-side lengths, m.
  """
  alpha = -jnp.expm1(-dt / p.motor_time_constant)
  step = jnp.clip(alpha * (target - l), -p.motor_speed_limit * dt, p.motor_speed_limit * dt)
  l = l + step
  e_max = elongation_at_tension(p.motor_tension_limit, p)
  return jnp.maximum(l, tendon_length - e_max)
