"""mjx_musc: differentiable simulation of tendon-driven musculoskeletal arms in MJX.

The package re-exports the sim layer (and the IK, and the errors) under short names:
``import mjx_musc as mm; mm.load_body()``. The names load on first use (PEP 562), so
``import mjx_musc`` (or ``import mjx_musc.cli``) imports neither JAX programs nor
``mujoco.mjx``, and changes no process-wide setting: the entry points set those with
:func:`mjx_musc.runtime.configure` (matmul precision, compilation cache, the quiet
``mujoco.mjx`` import; docs/design.md §6.5).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: ``module → names`` re-exported at the top level.
_EXPORTS: dict[str, tuple[str, ...]] = {
    "mjx_musc.sim.body": ("Body", "BodyConfig", "BodySpec", "MuscleUnitConfig", "load_body"),
    "mjx_musc.sim.control": ("LimiterParams", "StiffnessControlParams", "interpolate_keyframes",
                             "motor_target", "paper_limiter_params", "stiffness_compensation",
                             "tension_limiter"),
    "mjx_musc.errors": ("ConfigError", "NonFiniteRolloutError", "PhysicsSanityError"),
    "mjx_musc.protocol.ik": ("IKResult", "check_reachable", "solve_ik"),
    "mjx_musc.sim.human": ("ImpedanceHand", "PushProfile", "constant_push", "hand_force",
                           "no_hand", "no_push", "push_force", "sample_push_profile"),
    "mjx_musc.sim.muscle": ("MuscleUnitParams", "elastic_tension", "elongation_at_tension",
                            "motor_step", "muscle_tension"),
    "mjx_musc.sim.params": ("ControllerConfig", "LimiterConfig", "RealismConfig", "SimParams",
                            "broadcast_params", "sim_params", "validate_params"),
    "mjx_musc.sim.realism": ("RealismParams", "load_cell"),
    "mjx_musc.sim.simulate": ("Recording", "RolloutSpec", "RolloutState", "Scenario",
                              "batch_rollout", "batch_rollout_chunks", "batch_rollout_jit",
                              "check_finite", "compile_batch_rollout", "find_nonfinite",
                              "initial_data", "rollout", "rollout_segment", "rollout_spec",
                              "rollout_start", "validate_scenarios"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name: str) -> Any:
  """A re-exported name, imported from its module on first use."""
  module = _MODULE_OF.get(name)
  if module is None:
    raise AttributeError(f"module 'mjx_musc' has no attribute {name!r}")
  value = getattr(importlib.import_module(module), name)
  globals()[name] = value
  return value


def __dir__() -> list[str]:
  return sorted(set(globals()) | set(__all__))

