"""Configs (dataclass schemas, also Hydra's) and the traced parameter tree they build.

:class:`SimParams` gathers every parameter that sweeps vary — elastic constants, ``K``,
``f_bias``, limiter constants, force scale, friction, noise — as arrays, so changing
them does not recompile a rollout. Static settings (timing, indices) live in
:class:`mjx_musc.sim.simulate.RolloutSpec` and are hashed by ``jit``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc.sim.body import Body
from mjx_musc.sim.control import MM, LimiterParams, StiffnessControlParams
from mjx_musc.errors import ConfigError
from mjx_musc.schema import suggest
from mjx_musc.sim.muscle import MuscleUnitParams
from mjx_musc.sim.realism import RealismParams

Array = jax.Array


#: The engines a forward rollout runs on (:mod:`mjx_musc.sim.rollouts`): MJX (JAX, any device)
#: or C MuJoCo (CPU threads).
ROLLOUT_BACKENDS = ("mjx", "c")
#: What the ``backend`` config key accepts: ``auto`` is ``c`` where JAX runs on the CPU,
#: ``mjx`` elsewhere.
BACKEND_CHOICES = ROLLOUT_BACKENDS + ("auto",)


@dataclasses.dataclass
class LimiterConfig:
  """Muscle tension limiter (paper eq. 3); constants in the paper's mm/N."""

  enabled: bool = False
  f_max: float = 100.0
  c_minus_mm: float = 0.001
  c_plus_mm: float = 0.003
  c_gain_mm: float = 2.0


@dataclasses.dataclass
class ControllerConfig:
  """Low-level controller: periods and muscle stiffness control (paper eq. 1).

  Attributes:
    control_period: low-level period, s (paper 8 ms); a multiple of the physics step.
    keyframe_period: keyframe spacing of commands, s (paper 0.2 s).
    stiffness: ``K`` of muscle stiffness control, N/m (50 N/mm).
    f_bias: ``f_bias``, N.
    limiter: tension limiter settings.
  """

  control_period: float = 0.008
  keyframe_period: float = 0.2
  stiffness: float = 5.0e4
  f_bias: float = 10.0
  limiter: LimiterConfig = dataclasses.field(default_factory=LimiterConfig)


@dataclasses.dataclass
class RealismConfig:
  """Realism knobs (docs/design.md §2); moderate defaults, all off with ``enabled=False``.

  Attributes:
    enabled: master switch; ``False`` zeroes friction, noise, bias and degradation.
    joint_friction: Coulomb torque at every joint, N·m.
    joint_friction_velocity: tanh smoothing velocity, rad/s.
    tendon_friction: Coulomb force along every muscle path, N.
    tendon_friction_velocity: tanh smoothing velocity, m/s.
    sensor_noise_std: load-cell noise, N.
    sensor_bias: load-cell offset, N (≥ 0: the reading is ``f + bias``).
    elastic_degradation: fractional loss of elastic-element stiffness (0: the element
      the body model was trained on; set > 0 to test online adaptation).
    tendon_friction_overrides: ``{muscle: N}`` path friction of the muscles named, in
      place of ``tendon_friction`` (e.g. friction on the elbow muscles only, the paper's
      explanation of the drawing failure, §IV-D).
  """

  enabled: bool = True
  joint_friction: float = 0.05
  joint_friction_velocity: float = 0.05
  tendon_friction: float = 2.0
  tendon_friction_velocity: float = 0.005
  sensor_noise_std: float = 1.0
  sensor_bias: float = 0.0
  elastic_degradation: float = 0.0
  tendon_friction_overrides: dict[str, float] = dataclasses.field(default_factory=dict)


@struct.dataclass
class SimParams:
  """Every traced parameter of a rollout.

  Attributes:
    muscle: muscle-unit hardware constants.
    stiffness: muscle stiffness control ``K``, ``f_bias``.
    limiter: tension limiter constants and on/off.
    realism: friction and load-cell knobs.
    force_scale: ``()`` multiplies the simulated human's force.
  """

  muscle: MuscleUnitParams
  stiffness: StiffnessControlParams
  limiter: LimiterParams
  realism: RealismParams
  force_scale: Array


def _check(name: str, value: float, *, positive: bool = False, nonneg: bool = False) -> float:
  value = float(value)
  if not np.isfinite(value):
    raise ConfigError(f"{name} must be finite, got {value}")
  if positive and value <= 0:
    raise ConfigError(f"{name} must be > 0, got {value}")
  if nonneg and value < 0:
    raise ConfigError(f"{name} must be >= 0, got {value}")
  return value


def sim_params(
    body: Body,
    controller: ControllerConfig | None = None,
    realism: RealismConfig | None = None,
    *,
    force_scale: float = 1.0,
) -> SimParams:
  """Build the traced :class:`SimParams` for ``body`` from configs (validated).

  Raises:
    ConfigError: naming the field with a bad value.
  """
  c = controller or ControllerConfig()
  r = realism or RealismConfig()
  n, nv = body.n_muscles, body.mj_model.nv
  _check("controller.stiffness", c.stiffness, positive=True)
  _check("controller.f_bias", c.f_bias)
  lim = c.limiter
  _check("controller.limiter.f_max", lim.f_max, nonneg=True)
  for f in ("c_minus_mm", "c_plus_mm", "c_gain_mm"):
    _check(f"controller.limiter.{f}", getattr(lim, f), nonneg=True)
  for f in ("joint_friction", "tendon_friction", "sensor_noise_std"):
    _check(f"realism.{f}", getattr(r, f), nonneg=True)
  for f in ("joint_friction_velocity", "tendon_friction_velocity"):
    _check(f"realism.{f}", getattr(r, f), positive=True)
  _check("realism.sensor_bias", r.sensor_bias, nonneg=True)
  names = list(body.spec.muscle_names)
  tendon_friction = np.full(n, float(r.tendon_friction))
  for muscle, mu in (r.tendon_friction_overrides or {}).items():
    key = f"realism.tendon_friction_overrides.{muscle}"
    if muscle not in names:
      raise ConfigError(f"{key}: no muscle {muscle!r}{suggest(muscle, names)}; the body's "
                        f"muscles are {names}")
    tendon_friction[names.index(muscle)] = _check(key, mu, nonneg=True)
  deg = _check("realism.elastic_degradation", r.elastic_degradation, nonneg=True)
  if deg >= 1.0:
    raise ConfigError(f"realism.elastic_degradation must be < 1, got {deg}")
  _check("force_scale", force_scale, nonneg=True)

  on = 1.0 if r.enabled else 0.0
  f32 = lambda v, size=n: jnp.full((size,), v, dtype=jnp.float32)
  u = body.unit
  muscle = MuscleUnitParams(
      grommet_k1=jnp.asarray(u["grommet_k1"], jnp.float32),
      grommet_k2=jnp.asarray(u["grommet_k2"], jnp.float32),
      dyneema_k=jnp.asarray(u["dyneema_k"], jnp.float32),
      damping=jnp.asarray(u["damping"], jnp.float32),
      stiffness_scale=f32(1.0 - on * deg),
      motor_time_constant=jnp.asarray(u["motor_time_constant"], jnp.float32),
      motor_speed_limit=jnp.asarray(u["motor_speed_limit"], jnp.float32),
      motor_tension_limit=jnp.asarray(u["motor_tension_limit"], jnp.float32),
  )
  return SimParams(
      muscle=muscle,
      stiffness=StiffnessControlParams(stiffness=f32(c.stiffness), f_bias=f32(c.f_bias)),
      limiter=LimiterParams(f_max=f32(lim.f_max), c_minus=f32(lim.c_minus_mm * MM),
                            c_plus=f32(lim.c_plus_mm * MM), c_gain=f32(lim.c_gain_mm * MM),
                            enabled=f32(1.0 if lim.enabled else 0.0)),
      realism=RealismParams(
          joint_friction=f32(on * r.joint_friction, nv),
          joint_friction_velocity=f32(r.joint_friction_velocity, nv),
          tendon_friction=jnp.asarray(on * tendon_friction, jnp.float32),
          tendon_friction_velocity=f32(r.tendon_friction_velocity),
          sensor_noise_std=f32(on * r.sensor_noise_std),
          sensor_bias=f32(on * r.sensor_bias)),
      force_scale=jnp.asarray(force_scale, jnp.float32),
  )


def broadcast_params(params: SimParams, batch: int) -> SimParams:
  """Give every leaf a leading batch axis (the layout :func:`batch_rollout` takes)."""
  return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + jnp.shape(x)), params)


def validate_params(params: SimParams, n_muscles: int, nv: int, batch: int | None = None
                    ) -> None:
  """Check every leaf's shape; raise :class:`ConfigError` naming the bad field.

  Per-muscle leaves are ``(n_muscles,)``, the joint friction leaves ``(nv,)`` and
  ``force_scale`` a scalar, each after a leading ``batch`` axis when ``batch`` is given.
  """
  if not isinstance(params, SimParams):
    raise ConfigError(f"params: expected SimParams, got {type(params).__name__}")
  lead = () if batch is None else (batch,)
  for path, leaf in jax.tree_util.tree_leaves_with_path(params):
    name = "params" + jax.tree_util.keystr(path)
    if name.endswith(".force_scale"):
      per: tuple[int, ...] = ()
    elif name.startswith("params.realism.joint_friction"):
      per = (nv,)
    else:
      per = (n_muscles,)
    if tuple(jnp.shape(leaf)) != lead + per:
      hint = " (batched parameters: see mjx_musc.broadcast_params)" if batch else ""
      raise ConfigError(f"{name}: shape {tuple(jnp.shape(leaf))}, expected {lead + per}{hint}")
