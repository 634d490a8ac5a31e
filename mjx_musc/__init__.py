"""mjx_musc: differentiable simulation of tendon-driven musculoskeletal arms in MJX."""

from mjx_musc.body import Body, BodyConfig, BodySpec, MuscleUnitConfig, load_body
from mjx_musc.control import (LimiterParams, StiffnessControlParams, interpolate_keyframes,
                              motor_target, paper_limiter_params, stiffness_compensation,
                              tension_limiter)
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.human import (ImpedanceHand, PushProfile, constant_push, hand_force, no_hand,
                            no_push, push_force, sample_push_profile)
from mjx_musc.muscle import (MuscleUnitParams, elastic_tension, elongation_at_tension,
                             motor_step, muscle_tension)
from mjx_musc.params import (ControllerConfig, LimiterConfig, RealismConfig, SimParams,
                             broadcast_params, sim_params, validate_params)
from mjx_musc.realism import RealismParams, load_cell
from mjx_musc.simulate import (Recording, RolloutSpec, Scenario, batch_rollout,
                               check_finite, find_nonfinite, initial_data, rollout,
                               rollout_spec)

__version__ = "0.1.0"
