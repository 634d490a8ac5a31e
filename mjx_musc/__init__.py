"""mjx_musc: differentiable simulation of tendon-driven musculoskeletal arms in MJX."""

import contextlib as _contextlib
import io as _io
import os as _os

import jax as _jax

# Float32 matrix products at full float32 precision on every backend. JAX's default on
# NVIDIA GPUs rounds float32 matmul inputs to TF32 (10 mantissa bits): on an H200 that put
# the main job's original motion 4.5° off θ_ref (1° on the CPU) through CTRL's
# ill-conditioned tension solve and the MAE's differences of lengths. No effect on CPUs.
# MJX_MUSC_MATMUL_PRECISION (e.g. "default") overrides it.
_jax.config.update("jax_default_matmul_precision",
                   _os.environ.get("MJX_MUSC_MATMUL_PRECISION", "highest"))

# mujoco.mjx prints "Failed to import warp" on import when the optional MJX-Warp backend
# is absent; the project targets the JAX implementation, so that line is only noise.
with _contextlib.redirect_stdout(_io.StringIO()) as _out:
  from mujoco import mjx as _mjx  # noqa: F401
for _line in _out.getvalue().splitlines():
  if "import warp" not in _line and "import mujoco_warp" not in _line:
    print(_line)

from mjx_musc.sim.body import Body, BodyConfig, BodySpec, MuscleUnitConfig, load_body
from mjx_musc.sim.control import (LimiterParams, StiffnessControlParams, interpolate_keyframes,
                              motor_target, paper_limiter_params, stiffness_compensation,
                              tension_limiter)
from mjx_musc.errors import ConfigError, NonFiniteRolloutError, PhysicsSanityError
from mjx_musc.protocol.ik import IKResult, check_reachable, solve_ik
from mjx_musc.sim.human import (ImpedanceHand, PushProfile, constant_push, hand_force, no_hand,
                            no_push, push_force, sample_push_profile)
from mjx_musc.sim.muscle import (MuscleUnitParams, elastic_tension, elongation_at_tension,
                             motor_step, muscle_tension)
from mjx_musc.sim.params import (ControllerConfig, LimiterConfig, RealismConfig, SimParams,
                             broadcast_params, sim_params, validate_params)
from mjx_musc.sim.realism import RealismParams, load_cell
from mjx_musc.sim.simulate import (Recording, RolloutSpec, RolloutState, Scenario, batch_rollout,
                               batch_rollout_chunks, batch_rollout_jit, check_finite,
                               compile_batch_rollout, find_nonfinite, initial_data, rollout,
                               rollout_segment, rollout_spec, rollout_start,
                               validate_scenarios)

__version__ = "0.1.0"

__all__ = [
    "Body",
    "BodyConfig",
    "BodySpec",
    "ConfigError",
    "ControllerConfig",
    "IKResult",
    "ImpedanceHand",
    "LimiterConfig",
    "LimiterParams",
    "MuscleUnitConfig",
    "MuscleUnitParams",
    "NonFiniteRolloutError",
    "PhysicsSanityError",
    "PushProfile",
    "RealismConfig",
    "RealismParams",
    "Recording",
    "RolloutSpec",
    "RolloutState",
    "Scenario",
    "SimParams",
    "StiffnessControlParams",
    "batch_rollout",
    "batch_rollout_chunks",
    "batch_rollout_jit",
    "broadcast_params",
    "check_finite",
    "check_reachable",
    "compile_batch_rollout",
    "constant_push",
    "elastic_tension",
    "elongation_at_tension",
    "find_nonfinite",
    "hand_force",
    "initial_data",
    "interpolate_keyframes",
    "load_body",
    "load_cell",
    "motor_step",
    "motor_target",
    "muscle_tension",
    "no_hand",
    "no_push",
    "paper_limiter_params",
    "push_force",
    "rollout",
    "rollout_segment",
    "rollout_spec",
    "rollout_start",
    "sample_push_profile",
    "sim_params",
    "solve_ik",
    "stiffness_compensation",
    "tension_limiter",
    "validate_params",
    "validate_scenarios",
]
