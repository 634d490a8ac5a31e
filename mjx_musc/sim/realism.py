"""Error sources the learned body model cannot see (docs/design.md §2), as traced parameters.

* Friction / hysteresis: smooth Coulomb friction ``−μ·tanh(v/v_s)`` at every joint and
  along every muscle path (sheath friction: the skeleton feels ``f + μ_t·tanh(dL/dt/v_s)``
  while the load cell reads ``f``). Computed in JAX rather than with MuJoCo's
  ``frictionloss`` constraint, which halves MJX throughput (docs/design.md §7).
* Load-cell noise and bias: ``f_measured = f + bias + σ·N(0, 1)`` every control period.
* Elastic-element degradation: :attr:`MuscleUnitParams.stiffness_scale` ``= 1 − degradation``.

Defaults (documented in docs/model.md) are moderate and on; ``RealismConfig(enabled=False)``
switches every knob off for exact tests.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

Array = jax.Array


@struct.dataclass
class RealismParams:
  """Traced realism knobs.

  Attributes:
    joint_friction: Coulomb friction torque per DoF, N·m, ``(nv,)``.
    joint_friction_velocity: smoothing velocity ``v_s`` of the joint friction, rad/s.
    tendon_friction: Coulomb friction force along each muscle path, N, ``(n,)``.
    tendon_friction_velocity: smoothing velocity of the path friction, m/s.
    sensor_noise_std: load-cell noise standard deviation, N, ``(n,)``.
    sensor_bias: load-cell offset, N, ``(n,)``.
  """

  joint_friction: Array
  joint_friction_velocity: Array
  tendon_friction: Array
  tendon_friction_velocity: Array
  sensor_noise_std: Array
  sensor_bias: Array


def smooth_coulomb(mu: Array, velocity: Array, v_s: Array) -> Array:
  """Smooth Coulomb friction magnitude-signed force ``μ·tanh(v/v_s)`` (opposes ``v``)."""
  return mu * jnp.tanh(velocity / v_s)


def load_cell(f: Array, key: Array, p: RealismParams) -> Array:
  """Load-cell reading ``f + bias + σ·ε``, ``ε ~ N(0, 1)`` per muscle, N."""
  noise = jax.random.normal(key, f.shape, dtype=f.dtype)
  return f + p.sensor_bias + p.sensor_noise_std * noise
