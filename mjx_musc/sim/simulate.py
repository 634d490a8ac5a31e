"""Batched closed-loop rollouts of a musculoskeletal body in MJX.

One rollout runs ``T`` keyframes × ``ticks_per_keyframe`` control periods × ``substeps``
physics steps in nested ``lax.scan``; :func:`batch_rollout` vmaps it over scenarios and
parameters and is jitted once per :class:`RolloutSpec`. Only keyframe-rate signals are
returned (:class:`Recording`), never the whole ``mjx.Data`` per step.

A physics step mirrors C MuJoCo's ``mj_step1``/control/``mj_step2``: position and velocity
stages first, then the muscle units compute their tension from the *current* tendon
lengths ``L(θ)`` and the force goes in through the muscle actuators, then actuation,
acceleration, constraints (if the model has any) and the Euler integrator.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support

from mjx_musc import batching
from mjx_musc.sim import control, human, muscle, realism
from mjx_musc.sim.body import Body, BodySpec
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.sim.params import ControllerConfig, SimParams, validate_params

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class RolloutSpec:
  """Static settings of a rollout (hashed by ``jit``; changing one recompiles).

  Attributes:
    body: static indices of the body.
    n_keyframes: ``T``, keyframes per rollout.
    ticks_per_keyframe: control periods per keyframe (0.2 s / 8 ms = 25).
    substeps: physics steps per control period (8 ms / 2 ms = 4).
    dt: physics time step, s.
  """

  body: BodySpec
  n_keyframes: int
  ticks_per_keyframe: int = 25
  substeps: int = 4
  dt: float = 0.002

  @property
  def control_period(self) -> float:
    return self.dt * self.substeps

  @property
  def keyframe_period(self) -> float:
    return self.control_period * self.ticks_per_keyframe

  @property
  def duration(self) -> float:
    return self.keyframe_period * self.n_keyframes

  @property
  def physics_steps(self) -> int:
    return self.n_keyframes * self.ticks_per_keyframe * self.substeps


def _nearest_periods(period: float, base: float, divides: float | None = None) -> str:
  """The multiples of ``base`` nearest ``period`` (below and above), for an error message;
  with ``divides``, only those that also divide it (a control period must divide the
  keyframe period)."""
  def ok(k: int) -> bool:
    if divides is None:
      return True
    r = divides / (k * base)
    return abs(r - round(r)) < 1e-6
  k = max(1, int(np.floor(period / base + 1e-9)))
  below = next((j for j in range(k, 0, -1) if ok(j)), None)
  above = next((j for j in range(k + 1, k + 10_000) if ok(j)), None)
  found = [j for j in (below, above) if j is not None]
  return " or ".join(f"{j * base:.6g}" for j in found) if found else "none"


def require_euler(body: Body, prefix: str) -> None:
  """Raise :class:`ConfigError` (``<prefix> '<mjcf>' uses the <name> integrator; ...``) if
  the MJCF asks for another integrator than explicit Euler, the only one both rollouts
  step alike (:func:`physics_step` is Euler whatever the MJCF says)."""
  integrator = int(body.mj_model.opt.integrator)
  if integrator != int(mujoco.mjtIntegrator.mjINT_EULER):
    name = mujoco.mjtIntegrator(integrator).name.removeprefix("mjINT_")
    raise ConfigError(f"{prefix} {body.config.mjcf!r} uses the {name} integrator; the "
                      "rollouts (backend=mjx and backend=c) step explicit Euler only — set "
                      '<option integrator="Euler"/> in the MJCF')


def rollout_spec(body: Body, n_keyframes: int, controller: ControllerConfig | None = None
                 ) -> RolloutSpec:
  """The :class:`RolloutSpec` for ``body`` with the controller's periods.

  Raises:
    ConfigError: if the periods are not integer multiples of the physics step, or the
      MJCF asks for an integrator other than Euler (:func:`physics_step` integrates with
      explicit Euler whatever the MJCF says, and the C rollouts step the MJCF's own, so
      both backends refuse rather than one silently giving another trajectory).
  """
  c = controller or ControllerConfig()
  require_euler(body, "body.mjcf:")
  dt = float(body.mj_model.opt.timestep)
  if n_keyframes <= 0:
    raise ConfigError(f"n_keyframes must be > 0, got {n_keyframes}")
  sub = c.control_period / dt
  tpk = c.keyframe_period / c.control_period
  if abs(sub - round(sub)) > 1e-6 or round(sub) < 1:
    raise ConfigError(f"controller.control_period ({c.control_period}) must be a multiple "
                      f"of the MJCF timestep ({dt}); nearest valid: "
                      f"{_nearest_periods(c.control_period, dt, c.keyframe_period)}")
  if abs(tpk - round(tpk)) > 1e-6 or round(tpk) < 1:
    raise ConfigError(f"controller.keyframe_period ({c.keyframe_period}) must be a "
                      f"multiple of controller.control_period ({c.control_period}); nearest "
                      f"valid: {_nearest_periods(c.keyframe_period, c.control_period)}")
  return RolloutSpec(body=body.spec, n_keyframes=int(n_keyframes),
                     ticks_per_keyframe=int(round(tpk)), substeps=int(round(sub)), dt=dt)


@struct.dataclass
class Scenario:
  """One scenario's inputs (batch them with a leading axis for :func:`batch_rollout`).

  Attributes:
    qpos0: ``(nq,)`` initial joint positions (at rest).
    l0: ``(n,)`` initial motor-side muscle lengths, m.
    commands: ``(T, n)`` keyframed muscle-length commands ``l_cmd``, m.
    push: smooth random pushes at the force site.
    hand: impedance hand at the force site.
    key: PRNG key for the load-cell noise.
    delta_l_e0: ``(n,)`` initial tension-limiter state, m.
    mocap_pos: ``(n_mocap, 3)`` poses of the scene's mocap bodies (objects such as the
      box or the whiteboard; held for the whole rollout), m; ``None``: the model's.
    mocap_quat: ``(n_mocap, 4)`` their orientations (w, x, y, z); ``None``: the model's.
  """

  qpos0: Array
  l0: Array
  commands: Array
  push: human.PushProfile
  hand: human.ImpedanceHand
  key: Array
  delta_l_e0: Array
  mocap_pos: Array | None = None
  mocap_quat: Array | None = None


@struct.dataclass
class Recording:
  """Signals sampled at the end of every keyframe; leading axis ``T`` (then batch).

  Attributes:
    l: ``(T, n)`` encoder muscle lengths (motor side), m.
    f: ``(T, n)`` load-cell tensions (with noise/bias), N — what the controller sees.
    tension: ``(T, n)`` true tensions, N (hidden).
    delta_l_e: ``(T, n)`` tension-limiter state ``Δl_e``, m.
    theta: ``(T, n_joints)`` joint angles, rad (hidden ground truth).
    qvel: ``(T, n_joints)`` joint velocities, rad/s (hidden).
    tendon_length: ``(T, n)`` path lengths ``L(θ)``, m (hidden).
    site_pos: ``(T, n_sites, 3)`` positions of the recorded sites, m.
    contact_force: ``(T, n_contact_geoms)`` total contact normal force on each
      recorded geom, N.
    external_force: ``(T, 3)`` the simulated human's force at the force site, N.
  """

  l: Array
  f: Array
  tension: Array
  delta_l_e: Array
  theta: Array
  qvel: Array
  tendon_length: Array
  site_pos: Array
  contact_force: Array
  external_force: Array


def soft_limit_torque(spec: BodySpec, q: Array, qd: Array) -> Array:
  """Penalty torque outside the joint ranges: ``−k·(q − hi)₊ + k·(lo − q)₊ − c·q̇``."""
  lo = jnp.asarray([r[0] for r in spec.joint_range])
  hi = jnp.asarray([r[1] for r in spec.joint_range])
  over, under = q > hi, q < lo
  k, c = spec.joint_limit_stiffness, spec.joint_limit_damping
  tau = jnp.where(over, -k * (q - hi), 0.0) + jnp.where(under, k * (lo - q), 0.0)
  return tau - jnp.where(over | under, c * qd, 0.0)


def contact_normal_forces(model: mjx.Model, d: mjx.Data, geom_ids: tuple[int, ...]) -> Array:
  """Total contact normal force on each geom of ``geom_ids``, N, ``(len(geom_ids),)``."""
  ncon = d._impl.contact.geom.shape[0]
  if not geom_ids:
    return jnp.zeros((0,))
  if ncon == 0 or d._impl.efc_J.size == 0:
    return jnp.zeros((len(geom_ids),))
  normal = jnp.stack([mjx_support.contact_force(model, d, i)[0] for i in range(ncon)])
  geoms = d._impl.contact.geom  # (ncon, 2)
  ids = jnp.asarray(geom_ids)
  touch = (geoms[:, None, 0] == ids[None]) | (geoms[:, None, 1] == ids[None])
  return jnp.sum(jnp.where(touch, normal[:, None], 0.0), axis=0)


def _site_velocity(model: mjx.Model, d: mjx.Data, site: int, body: int) -> Array:
  jacp, _ = mjx.jac(model, d, d.site_xpos[site], body)
  return d.qvel @ jacp


def physics_step(
    model: mjx.Model, spec: RolloutSpec, params: SimParams, scenario: Scenario,
    d: mjx.Data, l: Array, target: Array, t: Array,
) -> tuple[mjx.Data, Array, dict[str, Array]]:
  """One physics step with the muscle units in the loop, starting at time ``t``.

  ``t`` is ``step index × dt`` rather than the float32 sum ``d.time``, so that force
  windows open on the same step on every device and in the C reference.

  Returns the new data, the new motor-side lengths and the signals observed at the
  start of the step (the instant whose tension was applied).
  """
  b = spec.body
  tid, aid, qadr, vadr = (np.asarray(x) for x in (b.tendon_ids, b.ctrl_ids,
                                                   b.qpos_adr, b.dof_adr))
  d = mjx.fwd_position(model, d)
  d = mjx.fwd_velocity(model, d)
  length = d.ten_length[tid]
  length_rate = d._impl.ten_velocity[tid]
  l_new = muscle.motor_step(l, target, length, params.muscle, spec.dt)
  l_rate = (l_new - l) / spec.dt
  f = muscle.muscle_tension(length - l_new, length_rate - l_rate, params.muscle)
  rp = params.realism
  path_friction = realism.smooth_coulomb(rp.tendon_friction, length_rate,
                                         rp.tendon_friction_velocity)
  ctrl = d.ctrl.at[aid].set(-(f + path_friction))

  q, qd = d.qpos[qadr], d.qvel[vadr]
  qfrc = -realism.smooth_coulomb(rp.joint_friction[vadr], qd, rp.joint_friction_velocity[vadr])
  if b.soft_joint_limits:
    qfrc = qfrc + soft_limit_torque(b, q, qd)
  qfrc_applied = jnp.zeros_like(d.qvel).at[vadr].set(qfrc)

  site_pos = d.site_xpos[b.force_site_id]
  site_vel = _site_velocity(model, d, b.force_site_id, b.force_body_id)
  ext = params.force_scale * (
      human.push_force(scenario.push, t)
      + human.hand_force(scenario.hand, t, site_pos, site_vel, spec.keyframe_period))
  torque = jnp.cross(site_pos - d.xipos[b.force_body_id], ext)
  xfrc = jnp.zeros_like(d.xfrc_applied).at[b.force_body_id].set(jnp.concatenate([ext, torque]))

  d = d.replace(ctrl=ctrl, qfrc_applied=qfrc_applied, xfrc_applied=xfrc)
  d = mjx.fwd_actuation(model, d)
  d = mjx.fwd_acceleration(model, d)
  if d._impl.efc_J.size == 0:
    d = d.replace(qacc=d.qacc_smooth)
  else:
    d = mjx.solve(model, d)
  obs = dict(
      tension=f, theta=q, qvel=qd, tendon_length=length, l=l_new,
      site_pos=d.site_xpos[np.asarray(b.record_site_ids, dtype=int)].reshape(-1, 3),
      contact_force=contact_normal_forces(model, d, b.contact_geom_ids),
      external_force=ext)
  d = mjx.euler(model, d)
  return d, l_new, obs


def initial_data(body: Body) -> mjx.Data:
  """A template ``mjx.Data`` for rollouts of ``body`` (shared by all scenarios)."""
  return mjx.make_data(body.mj_model)


@struct.dataclass
class RolloutState:
  """The state a rollout carries from one keyframe to the next (one scenario).

  Attributes:
    data: the ``mjx.Data``.
    l: ``(n,)`` motor-side muscle lengths, m.
    delta_l_e: ``(n,)`` tension-limiter state, m.
    tension: ``(n,)`` true tension the load cell reads next, N.
  """

  data: mjx.Data
  l: Array
  delta_l_e: Array
  tension: Array


def rollout_start(model: mjx.Model, data0: mjx.Data, params: SimParams, scenario: Scenario,
                  spec: RolloutSpec) -> RolloutState:
  """The state before the first keyframe: at rest at ``qpos0``, the motor at ``l0``."""
  d = data0.replace(qpos=scenario.qpos0.astype(data0.qpos.dtype),
                    qvel=jnp.zeros_like(data0.qvel))
  if scenario.mocap_pos is not None:  # the scene's objects where this scenario puts them
    d = d.replace(mocap_pos=scenario.mocap_pos.astype(data0.mocap_pos.dtype))
  if scenario.mocap_quat is not None:
    d = d.replace(mocap_quat=scenario.mocap_quat.astype(data0.mocap_quat.dtype))
  # The load cell reads the tension of the initial state from the first tick on.
  l0 = scenario.l0.astype(jnp.float32)
  d_pos = mjx.tendon(model, mjx.kinematics(model, d))
  tension0 = muscle.elastic_tension(d_pos.ten_length[np.asarray(spec.body.tendon_ids)] - l0,
                                    params.muscle)
  return RolloutState(data=d, l=l0, delta_l_e=scenario.delta_l_e0.astype(jnp.float32),
                      tension=tension0)


def rollout_segment(model: mjx.Model, params: SimParams, scenario: Scenario,
                    state: RolloutState, first_keyframe: Array, n_keyframes: int,
                    spec: RolloutSpec) -> tuple[RolloutState, Recording]:
  """Keyframes ``first_keyframe … first_keyframe + n_keyframes − 1`` of a rollout.

  A whole rollout is :func:`rollout_start` then one segment of ``spec.n_keyframes``;
  consecutive segments give the same trajectory (time, commands and noise are indexed
  by the global keyframe), so long horizons run in bounded memory (docs/design.md §7).

  Returns:
    The state after the segment and its :class:`Recording` (leading axis
    ``n_keyframes``).
  """
  tpk, sub = spec.ticks_per_keyframe, spec.substeps

  def reading(tension: Array, tick: Array) -> Array:
    return realism.load_cell(tension, jax.random.fold_in(scenario.key, tick), params.realism)

  def tick_fn(carry, tick):
    d, l, dle, tension, _ = carry
    f_meas = reading(tension, tick)
    l_cmd = control.interpolate_keyframes(scenario.commands, tick, tpk)
    dle = control.tension_limiter(dle, f_meas, params.limiter)
    target = control.motor_target(l_cmd, dle, f_meas, params.stiffness)

    def sub_fn(c, j):
      d, l, _ = c
      t = (tick * sub + j).astype(jnp.float32) * spec.dt
      d, l, obs = physics_step(model, spec, params, scenario, d, l, target, t)
      return (d, l, obs), None

    (d, l, obs), _ = jax.lax.scan(sub_fn, (d, l, _empty_obs(spec, model)), jnp.arange(sub))
    return (d, l, dle, obs["tension"], obs), None

  def keyframe_fn(carry, k):
    ticks = k * tpk + jnp.arange(tpk)
    carry, _ = jax.lax.scan(tick_fn, carry, ticks)
    d, l, dle, tension, obs = carry
    # The load-cell reading the controller takes at the next tick (same noise draw).
    f_rec = reading(tension, (k + 1) * tpk)
    rec = Recording(l=obs["l"], f=f_rec, tension=tension, delta_l_e=dle, theta=obs["theta"],
                    qvel=obs["qvel"], tendon_length=obs["tendon_length"],
                    site_pos=obs["site_pos"], contact_force=obs["contact_force"],
                    external_force=obs["external_force"])
    return carry, rec

  carry = (state.data, state.l, state.delta_l_e, state.tension, _empty_obs(spec, model))
  keyframes = jnp.asarray(first_keyframe, jnp.int32) + jnp.arange(n_keyframes)
  (d, l, dle, tension, _), recording = jax.lax.scan(keyframe_fn, carry, keyframes)
  return RolloutState(data=d, l=l, delta_l_e=dle, tension=tension), recording


def rollout(model: mjx.Model, data0: mjx.Data, params: SimParams, scenario: Scenario,
            spec: RolloutSpec) -> Recording:
  """Run one scenario and record keyframe-rate signals (pure; vmap/jit it)."""
  state = rollout_start(model, data0, params, scenario, spec)
  return rollout_segment(model, params, scenario, state, 0, spec.n_keyframes, spec)[1]


def _empty_obs(spec: RolloutSpec, model: mjx.Model) -> dict[str, Array]:
  b = spec.body
  n, nj = b.n_muscles, len(b.qpos_adr)
  z = lambda *s: jnp.zeros(s, dtype=jnp.float32)
  return dict(tension=z(n), theta=z(nj), qvel=z(nj), tendon_length=z(n), l=z(n),
              site_pos=z(len(b.record_site_ids), 3), contact_force=z(len(b.contact_geom_ids)),
              external_force=z(3))


@functools.partial(jax.jit, static_argnames=("spec",))
def batch_rollout_jit(model: mjx.Model, data0: mjx.Data, params: SimParams,
                      scenarios: Scenario, spec: RolloutSpec) -> Recording:
  """The compiled program behind :func:`batch_rollout` (no input checks)."""
  fn = lambda p, s: rollout(model, data0, p, s, spec)
  return jax.vmap(fn)(params, scenarios)


def validate_scenarios(scenarios: Scenario, spec: RolloutSpec, nq: int) -> int:
  """Check a batched :class:`Scenario` against ``spec``; return the batch size.

  Raises:
    ConfigError: naming the field whose shape is wrong.
  """
  n, T = spec.body.n_muscles, spec.n_keyframes
  qpos = jnp.shape(scenarios.qpos0)
  if len(qpos) != 2:
    raise ConfigError(f"scenarios.qpos0: shape {qpos}, expected (B, {nq})")
  B = qpos[0]
  want = dict(qpos0=(B, nq), l0=(B, n), commands=(B, T, n), delta_l_e0=(B, n), key=(B, 2))
  for name, shape in want.items():
    got = tuple(jnp.shape(getattr(scenarios, name)))
    if got != shape:
      raise ConfigError(f"scenarios.{name}: shape {got}, expected {shape}"
                        + (" (T = spec.n_keyframes)" if name == "commands" else ""))
  for group in ("push", "hand"):
    for path, leaf in jax.tree_util.tree_leaves_with_path(getattr(scenarios, group)):
      if jnp.ndim(leaf) == 0 or jnp.shape(leaf)[0] != B:
        raise ConfigError(f"scenarios.{group}{jax.tree_util.keystr(path)}: shape "
                          f"{jnp.shape(leaf)}, expected a leading batch axis of {B}")
  n_mocap = int(spec.body.n_mocap)
  for name, width in (("mocap_pos", 3), ("mocap_quat", 4)):
    value = getattr(scenarios, name)
    if value is not None and tuple(jnp.shape(value)) != (B, n_mocap, width):
      raise ConfigError(f"scenarios.{name}: shape {tuple(jnp.shape(value))}, expected "
                        f"({B}, {n_mocap}, {width}) (the model has {n_mocap} mocap bodies)")
  if jnp.shape(scenarios.hand.target)[1:] != (T, 3):
    raise ConfigError(f"scenarios.hand.target: shape {jnp.shape(scenarios.hand.target)}, "
                      f"expected ({B}, {T}, 3)")
  return B


def batch_rollout(model: mjx.Model, data0: mjx.Data, params: SimParams, scenarios: Scenario,
                  spec: RolloutSpec) -> Recording:
  """Run ``B`` scenarios in one compiled program: ``vmap`` over ``lax.scan``.

  Args:
    model: the body's ``mjx.Model`` (shared by all scenarios).
    data0: template data from :func:`initial_data`.
    params: :class:`SimParams` with a leading batch axis ``B`` on every leaf
      (:func:`mjx_musc.sim.params.broadcast_params` makes one from shared values). Values
      are traced: changing them does not recompile.
    scenarios: :class:`Scenario` with a leading batch axis ``B``.
    spec: static settings.

  Returns:
    :class:`Recording` with leading axes ``(B, T)``.

  Raises:
    ConfigError: when a scenario or parameter field has the wrong shape.
  """
  batch = validate_scenarios(scenarios, spec, int(data0.qpos.shape[0]))
  validate_params(params, spec.body.n_muscles, int(data0.qvel.shape[0]), batch)
  return batch_rollout_jit(model, data0, _rollout_inputs(params), _rollout_inputs(scenarios),
                           spec)


def _rollout_inputs(tree: Any) -> Any:
  """``tree`` as :func:`batch_rollout_jit` takes it: :func:`canonical_floats`, and leaves
  committed to the default device taken through the host (then uncommitted there).

  Such leaves (outputs of programs with committed inputs, e.g. the scenario builders'
  ``qpos0``) lower another module than the same values uncommitted; through the host they
  enter as :func:`batch_rollout_chunks`' chunks do: one program for both. Leaves committed
  to other devices, or sharded over several, stay where they are.
  """
  dev = _default_device()
  return jax.tree.map(lambda x: np.asarray(x) if getattr(x, "committed", False)
                      and x.devices() == {dev} else x, canonical_floats(tree))


def compile_batch_rollout(model: mjx.Model, data0: mjx.Data, params: SimParams,
                          scenarios: Scenario, spec: RolloutSpec):
  """Ahead-of-time compile :func:`batch_rollout` for these shapes (to time compiles apart).

  Returns:
    ``run(params, scenarios) -> Recording`` for inputs of the same shapes.
  """
  batch = validate_scenarios(scenarios, spec, int(data0.qpos.shape[0]))
  validate_params(params, spec.body.n_muscles, int(data0.qvel.shape[0]), batch)
  compiled = batch_rollout_jit.lower(model, data0, _rollout_inputs(params),
                                     _rollout_inputs(scenarios), spec=spec).compile()

  def run(params: SimParams, scenarios: Scenario) -> Recording:
    return compiled(model, data0, _rollout_inputs(params), _rollout_inputs(scenarios))
  return run


@functools.partial(jax.jit, static_argnames=("spec", "keep"))
def _rollout_signals_jit(model: mjx.Model, data0: mjx.Data, params: SimParams,
                         scenarios: Scenario, spec: RolloutSpec, keep: tuple[str, ...]
                         ) -> dict[str, Array]:
  rec = jax.vmap(lambda p, s: rollout(model, data0, p, s, spec))(params, scenarios)
  return {k: getattr(rec, k) for k in keep}  # the rest is never materialised


@functools.partial(jax.jit, static_argnames=("spec",))
def _rollout_start_jit(model: mjx.Model, data0: mjx.Data, params: SimParams,
                       scenarios: Scenario, spec: RolloutSpec) -> RolloutState:
  return jax.vmap(lambda p, s: rollout_start(model, data0, p, s, spec))(params, scenarios)


@functools.partial(jax.jit, static_argnames=("spec", "n_keyframes", "keep"))
def _rollout_segment_jit(model: mjx.Model, params: SimParams, scenarios: Scenario,
                         state: RolloutState, first_keyframe: Array, spec: RolloutSpec,
                         n_keyframes: int, keep: tuple[str, ...]
                         ) -> tuple[RolloutState, dict[str, Array]]:
  state, rec = jax.vmap(lambda p, s, st: rollout_segment(
      model, p, s, st, first_keyframe, n_keyframes, spec))(params, scenarios, state)
  return state, {k: getattr(rec, k) for k in keep}


def rollout_programs_compiled() -> int:
  """How many rollout programs (shapes × static settings) this process has compiled — for
  checking that a sweep compiles no more than one run."""
  return sum(f._cache_size() for f in (batch_rollout_jit, _rollout_signals_jit,
                                       _rollout_start_jit, _rollout_segment_jit))


def check_chunked_request(body: Body, params: SimParams, scenarios: Scenario,
                          spec: RolloutSpec, *, chunk: int, keep: Sequence[str],
                          outputs: Sequence[str] | None
                          ) -> tuple[int, tuple[str, ...], tuple[str, ...]]:
  """The input checks of :func:`batch_rollout_chunks` (shared by every backend).

  Returns:
    ``(B, keep, outputs)`` with ``outputs`` defaulting to ``keep``.

  Raises:
    ConfigError: naming the bad field, signal or chunk.
  """
  batch = validate_scenarios(scenarios, spec, int(body.mj_model.nq))
  validate_params(params, spec.body.n_muscles, int(body.mj_model.nv), batch)
  keep = tuple(keep)
  outputs = keep if outputs is None else tuple(outputs)
  unknown = [k for k in keep + outputs if k not in Recording.__dataclass_fields__]
  if unknown:
    raise ConfigError(f"keep: unknown recording signal(s) {unknown}; valid: "
                      f"{list(Recording.__dataclass_fields__)}")
  if set(outputs) - set(keep):
    raise ConfigError(f"outputs {sorted(set(outputs) - set(keep))} are not in keep {keep}")
  if chunk < 1:
    raise ConfigError(f"chunk must be >= 1, got {chunk}")
  return batch, keep, outputs


def batch_rollout_chunks(body: Body, params: SimParams, scenarios: Scenario,
                         spec: RolloutSpec, *, chunk: int,
                         keep: Sequence[str] = ("theta",),
                         outputs: Sequence[str] | None = None,
                         time_chunk: int | None = None,
                         devices: Sequence[jax.Device] | None = None,
                         callback: Callable[[int, int], None] | None = None
                         ) -> dict[str, np.ndarray]:
  """Batched rollouts of any size in bounded memory, on every local device.

  The batch runs ``chunk`` rollouts per call of one compiled program (the last chunk
  padded by repeating rows), so every batch size shares a compile and memory is bounded
  by ``chunk``. Only the signals ``keep`` are computed into outputs and gathered to the
  host after each chunk. With ``time_chunk`` the horizon runs in segments of that many
  keyframes (state carried on the device; the same trajectory), so device memory does not
  grow with ``T``. With several ``devices`` each chunk is sharded over them along the
  batch axis (``NamedSharding``; the model is replicated): the same results as one device.

  Args:
    body: the simulated body.
    params: batched parameters ``(B, ...)``.
    scenarios: batched scenarios ``(B, ...)``.
    spec: static rollout settings.
    chunk: rollouts per compiled call (rounded up to a multiple of the device count).
    keep: :class:`Recording` fields the compiled program computes.
    outputs: the subset of ``keep`` returned (default: all of ``keep``); dropped per
      chunk, so calls that need fewer signals can share one compiled program.
    time_chunk: keyframes per segment (``None``: the whole horizon in one program).
    devices: devices to shard over (``None``: all local devices).
    callback: ``callback(done, total)`` after each chunk.

  Returns:
    ``{name: (B, T, ...) NumPy array}``.

  Raises:
    ConfigError: for inputs of the wrong shape or a bad ``chunk``/``time_chunk``.
  """
  batch, keep, outputs = check_chunked_request(body, params, scenarios, spec, chunk=chunk,
                                               keep=keep, outputs=outputs)
  T = spec.n_keyframes
  seg = T if time_chunk is None else int(time_chunk)
  if seg < 1:
    raise ConfigError(f"time_chunk must be >= 1 keyframe, got {time_chunk}")
  devices = list(devices) if devices is not None else jax.local_devices()
  chunk = -(-int(chunk) // len(devices)) * len(devices)
  model, data0 = body.mjx_model, initial_data(body)
  rows = chunk_sharding(devices)
  if len(devices) > 1:
    model, data0 = jax.device_put((model, data0), replicated_sharding(devices))
  whole = WholeHorizonProgram(tuple(keep))
  done = [0]

  def run(p: SimParams, s: Scenario) -> dict[str, Array]:
    p, s = place_rows(p, rows), place_rows(s, rows)
    if seg >= T:
      out = whole(model, data0, p, s, spec)
    else:
      state = _rollout_start_jit(model, data0, p, s, spec)
      parts = []
      for k0 in range(0, T, seg):
        state, part = _rollout_segment_jit(model, p, s, state, jnp.int32(k0), spec,
                                           min(seg, T - k0), keep)
        parts.append(jax.device_get(part))  # off the device before the next segment
      out = {k: np.concatenate([q[k] for q in parts], axis=1) for k in outputs}
    out = jax.device_get({k: out[k] for k in outputs})
    done[0] = min(done[0] + chunk, batch)
    if callback is not None:
      callback(done[0], batch)
    return out

  return batching.map_chunks(run, canonical_floats(params), canonical_floats(scenarios),
                             chunk=chunk, host=True)


def _default_device() -> jax.Device:
  """Where uncommitted arrays go (``jax_default_device`` or the first device)."""
  return next(iter(jax.device_put(np.zeros((), np.float32)).devices()))


def chunk_sharding(devices: Sequence[jax.Device]) -> jax.sharding.Sharding | None:
  """Where :func:`batch_rollout_chunks` puts a chunk's rows: split along the batch axis
  over several ``devices`` (``NamedSharding``), on one other device committed to it, and on
  the default device ``None`` — uncommitted, as arrays made from host data are, so a chunk
  runs the program :func:`batch_rollout` compiles for the same shapes (a committed argument
  lowers another module, docs/design.md §6.8). Benchmarks lower their programs with it."""
  devices = list(devices)
  if len(devices) > 1:
    return NamedSharding(Mesh(np.asarray(devices), ("batch",)), PartitionSpec("batch"))
  if devices[0] == _default_device():
    return None
  return jax.sharding.SingleDeviceSharding(devices[0])


def replicated_sharding(devices: Sequence[jax.Device]) -> jax.sharding.Sharding:
  """The model's and template data's sharding over several ``devices``: replicated."""
  return NamedSharding(Mesh(np.asarray(list(devices)), ("batch",)), PartitionSpec())


def place_rows(tree: Any, sharding: jax.sharding.Sharding | None) -> Any:
  """Put ``tree``'s rows as :func:`chunk_sharding` says; with ``None``, leaves committed to a
  device (outputs of programs with committed inputs) go through the host, uncommitted."""
  if sharding is not None:
    return jax.device_put(tree, sharding)
  return jax.tree.map(lambda x: np.asarray(x) if getattr(x, "committed", False) else x, tree)


@dataclasses.dataclass(frozen=True)
class WholeHorizonProgram:
  """The compiled program of a whole-horizon chunk that computes the signals ``keep``.

  Every signal is :func:`batch_rollout_jit`'s program (not a second one of the same
  rollout); fewer are ``_rollout_signals_jit``'s, which never materialises the rest. Called
  as ``(model, data0, params, scenarios, spec) -> {name: (B, T, ...)}``; :meth:`lower`
  takes the same arguments (ahead of time; ``ShapeDtypeStruct`` leaves welcome).
  """

  keep: tuple[str, ...]

  @property
  def every_signal(self) -> bool:
    return set(self.keep) == set(Recording.__dataclass_fields__)

  def __call__(self, model: mjx.Model, data0: mjx.Data, params: SimParams,
               scenarios: Scenario, spec: RolloutSpec) -> dict[str, Array]:
    if self.every_signal:
      rec = batch_rollout_jit(model, data0, params, scenarios, spec)
      return {k: getattr(rec, k) for k in self.keep}
    return _rollout_signals_jit(model, data0, params, scenarios, spec, self.keep)

  def lower(self, model: Any, data0: Any, params: Any, scenarios: Any, spec: RolloutSpec
            ) -> Any:
    if self.every_signal:
      return batch_rollout_jit.lower(model, data0, params, scenarios, spec=spec)
    return _rollout_signals_jit.lower(model, data0, params, scenarios, spec=spec,
                                      keep=self.keep)


def canonical_floats(tree):
  """Cast floating leaves to strongly typed float32.

  ``jit`` keys its cache on dtypes and weak types: a Python scalar turned into an array
  (weakly typed) would otherwise recompile the rollout for the same shapes.
  """
  def cast(x):
    x = jnp.asarray(x)
    return x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x
  return jax.tree.map(cast, tree)


def find_nonfinite(rec: Recording) -> tuple[np.ndarray, list[str]]:
  """Scenario indices (leading axis) whose recording holds NaN/inf, and which signals."""
  bad = None
  signals: list[str] = []
  for name in Recording.__dataclass_fields__:
    x = np.asarray(getattr(rec, name))
    if x.size == 0:
      continue
    row = ~np.isfinite(x.reshape(x.shape[0], -1)).all(axis=1)
    if row.any():
      signals.append(name)
    bad = row if bad is None else bad | row
  return (np.where(bad)[0] if bad is not None else np.zeros(0, int)), signals


def check_finite(rec: Recording, context: str = "") -> None:
  """Raise :class:`NonFiniteRolloutError` naming the scenarios with NaN/inf."""
  idx, signals = find_nonfinite(rec)
  if idx.size:
    raise NonFiniteRolloutError(idx, signals, context)
