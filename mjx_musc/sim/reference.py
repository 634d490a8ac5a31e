"""The muscle-unit law and low-level controller stepped in C MuJoCo with a NumPy controller.

Two uses (docs/design.md §6 "physics against C MuJoCo", §7 "the fair CPU baseline"):

* :func:`reference_rollout`: one scenario, one ``mujoco.MjData``, stepped with
  ``mj_step1`` → muscle units and controller in NumPy (float64) → ``mj_step2``. It
  mirrors :func:`mjx_musc.sim.simulate.rollout` operation by operation, so the MJX rollout
  (float32) can be checked against it.
* :class:`BatchReference`: ``B`` simulations of a persistent ``mujoco.batch.Batch``
  stepped on its threads, the law either compiled into ``mj_step`` as its control
  callback (:mod:`mjx_musc.sim.compiled_law`, ``muscle_law.c``: one ``Batch.step`` per
  keyframe) or vectorised in NumPy between steps; the ``backend=c`` rollouts and the CPU
  baseline of the benchmarks. It gives the trajectories of :func:`reference_rollout`
  (the compiled law to ~1e-10 relative: libm's ``sin``/``tanh`` round unlike NumPy's).
* :func:`exact_posture_commands`: the exact-model CTRL of held postures in C MuJoCo and
  NumPy (``backend=c``'s MAE data commands, with no XLA compile).

Conventions are those of :mod:`mjx_musc.sim.simulate`: every physics step the muscle
tensions are computed from the *current* path lengths ``L(θ)`` and rates (position and
velocity stages of the step's start state) and go in through the muscle actuators as
``−(f + path friction)``; joint friction and soft joint limits go in ``qfrc_applied``;
the simulated human's force goes in ``xfrc_applied`` of the force body at its centre of
mass with the torque ``(site − xipos) × F``. The controller runs every ``substeps``
physics steps on the load-cell reading of the previous step's tension; a keyframe
records the observations of its last physics step's start and the reading the next
tick will take (:class:`mjx_musc.sim.simulate.Recording`).

The load-cell noise is drawn with ``jax.random`` exactly as the MJX rollout draws it
(``noise="jax"``, on the CPU), so noisy rollouts match too; ``noise="numpy"`` draws it
with a NumPy generator instead (the same distribution, other numbers; the cheaper
choice for benchmarks).

Example::

  rec = reference_rollout(body, params, scenario, spec)      # one scenario
  ref = BatchReference(body, nsim=64)                         # all CPU cores
  recs = ref.rollout(batched_params, scenarios, spec)        # (B, T, ...) arrays
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import batch as mj_batch

from mjx_musc.sim import compiled_law
from mjx_musc.sim.body import Body, BodySpec, mocap_poses
from mjx_musc.errors import ConfigError
from mjx_musc.sim.params import SimParams
from mjx_musc.sim.simulate import Recording, RolloutSpec, Scenario, require_euler

NOISE_MODES = ("jax", "numpy")
LAW_MODES = ("auto", "compiled", "numpy")


def _np_tree(tree: Any) -> Any:
  """Every leaf of ``tree`` as a float64 NumPy array (integers and keys kept as-is)."""
  def conv(x):
    x = np.asarray(x)
    return x.astype(np.float64) if np.issubdtype(x.dtype, np.floating) else x
  return jax.tree.map(conv, tree)


def _batched_params(params: SimParams, batch: int) -> SimParams:
  """``params`` as float64 NumPy with a leading batch axis ``batch``."""
  p = _np_tree(params)
  if np.ndim(p.force_scale) == 0:
    return jax.tree.map(lambda x: np.broadcast_to(x, (batch,) + x.shape), p)
  if np.shape(p.force_scale) != (batch,):
    raise ConfigError(f"params: batch axis {np.shape(p.force_scale)}, expected ({batch},)")
  return p


# ----------------------------------------------------------------------------------------
# The law in NumPy, vectorised over a leading batch axis (formulas of muscle.py,
# control.py, realism.py, human.py and simulate.soft_limit_torque).


def clip_norm(v: np.ndarray, max_norm: np.ndarray) -> np.ndarray:
  """:func:`mjx_musc.sim.human.clip_norm` over the last axis; ``max_norm`` ``(B,)``."""
  n = np.sqrt(np.sum(v * v, axis=-1, keepdims=True) + 1e-12)
  return v * np.minimum(1.0, max_norm[:, None] / n)


def push_force(p: Any, t: np.ndarray) -> np.ndarray:
  """:func:`mjx_musc.sim.human.push_force` for ``B`` profiles at times ``t`` ``(B,)``, ``(B, 3)``."""
  tau = t[:, None] - p.start  # (B, K)
  inside = (tau >= 0.0) & (tau <= p.duration)
  env = np.where(inside, np.sin(np.pi * tau / p.duration) ** 2, 0.0)
  arg = 2.0 * np.pi * p.wobble_frequency[..., None] * tau[:, :, None, None] + p.wobble_phase
  wobble = np.sum(p.wobble_amplitude * np.sin(arg), axis=2)  # (B, K, 3)
  force = np.sum(env[..., None] * (p.mean_force + wobble), axis=1)
  return clip_norm(force, p.max_force)


def hand_force(h: Any, t: np.ndarray, pos: np.ndarray, vel: np.ndarray,
               keyframe_dt: float) -> np.ndarray:
  """:func:`mjx_musc.sim.human.hand_force` for ``B`` hands, ``(B, 3)``."""
  n_key = h.target.shape[1]
  s = t / keyframe_dt - 1.0
  k = np.clip(np.floor(s), 0, n_key - 1).astype(np.int64)
  k1 = np.minimum(k + 1, n_key - 1)
  w = np.clip(s - k, 0.0, 1.0)[:, None]
  rows = np.arange(t.shape[0])
  goal = h.target[rows, k] + w * (h.target[rows, k1] - h.target[rows, k])
  f = clip_norm(h.stiffness[:, None] * (goal - pos) - h.damping[:, None] * vel, h.max_force)
  active = (t >= h.start) & (t < h.stop)
  return np.where(active[:, None], f, 0.0)


def hand_active(h: Any, t: np.ndarray) -> np.ndarray:
  """Which hands hold the site at times ``t`` ``(B,)``."""
  return (t >= h.start) & (t < h.stop)


def elongation_at_tension(f: np.ndarray, mp: Any) -> np.ndarray:
  """:func:`mjx_musc.sim.muscle.elongation_at_tension` ``g⁻¹(f)`` in NumPy, m."""
  s = mp.stiffness_scale
  k1, k2, kd = mp.grommet_k1 * s, mp.grommet_k2 * s, mp.dyneema_k * s
  fp = np.maximum(f, 0.0)
  return 2.0 * fp / (k1 + np.sqrt(k1 * k1 + 4.0 * k2 * fp)) + fp / kd


@dataclasses.dataclass
class NumpyLaw:
  """Muscle units, friction and low-level control of ``B`` simulations in NumPy (float64).

  Built from batched :class:`~mjx_musc.sim.params.SimParams` by :meth:`from_params`; all
  arrays are ``(B, n)`` (muscles), ``(B, nj)`` (joints) or ``(B,)``.
  """

  k1: np.ndarray
  k2: np.ndarray
  kd: np.ndarray
  damping: np.ndarray
  alpha: np.ndarray  # motor servo gain per step, -expm1(-dt/τ)
  max_step: np.ndarray  # speed limit × dt
  e_max: np.ndarray  # elongation at the motor tension limit
  stiffness: np.ndarray
  f_bias: np.ndarray
  f_max: np.ndarray
  c_minus: np.ndarray
  c_plus: np.ndarray
  c_gain: np.ndarray
  limiter_enabled: np.ndarray
  joint_friction: np.ndarray  # (B, nj), at the body's DoFs
  joint_friction_velocity: np.ndarray
  tendon_friction: np.ndarray
  tendon_friction_velocity: np.ndarray
  sensor_noise_std: np.ndarray
  sensor_bias: np.ndarray
  force_scale: np.ndarray  # (B,)
  joint_lo: np.ndarray  # (nj,)
  joint_hi: np.ndarray
  soft_joint_limits: bool
  joint_limit_stiffness: float
  joint_limit_damping: float
  dt: float

  @classmethod
  def from_params(cls, params: SimParams, spec: RolloutSpec) -> NumpyLaw:
    """Precompute the law's constants from batched float64 ``params``."""
    b = spec.body
    mp, rp = params.muscle, params.realism
    s = mp.stiffness_scale
    k1, k2, kd = mp.grommet_k1 * s, mp.grommet_k2 * s, mp.dyneema_k * s
    vadr = np.asarray(b.dof_adr, dtype=int)
    c = np.ascontiguousarray
    return cls(
        k1=c(k1), k2=c(k2), kd=c(kd), damping=c(mp.damping),
        alpha=c(-np.expm1(-spec.dt / mp.motor_time_constant)),
        max_step=c(mp.motor_speed_limit * spec.dt),
        e_max=c(elongation_at_tension(mp.motor_tension_limit, mp)),
        stiffness=c(params.stiffness.stiffness), f_bias=c(params.stiffness.f_bias),
        f_max=c(params.limiter.f_max), c_minus=c(params.limiter.c_minus),
        c_plus=c(params.limiter.c_plus), c_gain=c(params.limiter.c_gain),
        limiter_enabled=c(params.limiter.enabled),
        joint_friction=c(rp.joint_friction[:, vadr]),
        joint_friction_velocity=c(rp.joint_friction_velocity[:, vadr]),
        tendon_friction=c(rp.tendon_friction),
        tendon_friction_velocity=c(rp.tendon_friction_velocity),
        sensor_noise_std=c(rp.sensor_noise_std), sensor_bias=c(rp.sensor_bias),
        force_scale=c(params.force_scale),
        joint_lo=np.asarray([r[0] for r in b.joint_range], dtype=np.float64),
        joint_hi=np.asarray([r[1] for r in b.joint_range], dtype=np.float64),
        soft_joint_limits=bool(b.soft_joint_limits),
        joint_limit_stiffness=float(b.joint_limit_stiffness),
        joint_limit_damping=float(b.joint_limit_damping),
        dt=float(spec.dt))

  def elastic_tension(self, e: np.ndarray) -> np.ndarray:
    """:func:`mjx_musc.sim.muscle.elastic_tension`."""
    ep = np.maximum(e, 0.0)
    c = 1.0 / self.kd
    a = self.k2 * c * c
    b = 1.0 + self.k1 * c + 2.0 * self.k2 * c * ep
    cc = self.k1 * ep + self.k2 * ep * ep
    disc = np.maximum(b * b - 4.0 * a * cc, 0.0)
    return 2.0 * cc / (b + np.sqrt(disc))

  def muscle_tension(self, e: np.ndarray, e_rate: np.ndarray) -> np.ndarray:
    """:func:`mjx_musc.sim.muscle.muscle_tension`."""
    taut = e > 0.0
    f = self.elastic_tension(e) + np.where(taut, self.damping * e_rate, 0.0)
    return np.where(taut, np.maximum(f, 0.0), 0.0)

  def motor_step(self, l: np.ndarray, target: np.ndarray, length: np.ndarray) -> np.ndarray:
    """:func:`mjx_musc.sim.muscle.motor_step`."""
    l = l + np.clip(self.alpha * (target - l), -self.max_step, self.max_step)
    return np.maximum(l, length - self.e_max)

  def tension_limiter(self, delta_l_e: np.ndarray, f: np.ndarray) -> np.ndarray:
    """:func:`mjx_musc.sim.control.tension_limiter`."""
    d = np.abs(f - self.f_max)
    up = delta_l_e + np.minimum(self.c_gain * d - delta_l_e, self.c_plus * d)
    down = delta_l_e + np.maximum(-delta_l_e, -self.c_minus * d)
    return np.where(f > self.f_max, up, down) * self.limiter_enabled

  def motor_target(self, l_cmd: np.ndarray, delta_l_e: np.ndarray, f: np.ndarray
                   ) -> np.ndarray:
    """:func:`mjx_musc.sim.control.motor_target` (``l_cmd + Δl_e − l_comp(f)``)."""
    return l_cmd + delta_l_e + (f - self.f_bias) / self.stiffness

  def joint_torque(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Joint friction plus :func:`mjx_musc.sim.simulate.soft_limit_torque`, ``(B, nj)``."""
    tau = -self.joint_friction * np.tanh(qd / self.joint_friction_velocity)
    if self.soft_joint_limits:
      over, under = q > self.joint_hi, q < self.joint_lo
      k, c = self.joint_limit_stiffness, self.joint_limit_damping
      tau = (tau + np.where(over, -k * (q - self.joint_hi), 0.0)
             + np.where(under, k * (self.joint_lo - q), 0.0)
             - np.where(over | under, c * qd, 0.0))
    return tau

  def path_friction(self, length_rate: np.ndarray) -> np.ndarray:
    """Sheath friction along the muscle paths, N (:func:`mjx_musc.sim.realism.smooth_coulomb`)."""
    return self.tendon_friction * np.tanh(length_rate / self.tendon_friction_velocity)


def interpolate_keyframes(keyframes: np.ndarray, tick: int, ticks_per_keyframe: int
                          ) -> np.ndarray:
  """:func:`mjx_musc.sim.control.interpolate_keyframes` for ``(B, T, n)`` keyframes."""
  k = tick // ticks_per_keyframe
  w = (tick % ticks_per_keyframe + 1) / ticks_per_keyframe
  prev = keyframes[:, max(k - 1, 0)]
  return prev + w * (keyframes[:, k] - prev)


@functools.partial(jax.jit, static_argnames=("n", "count"))
def _jax_noise(keys: jax.Array, first_tick: jax.Array, n: int, count: int) -> jax.Array:
  """The MJX rollout's load-cell noise ``N(0, 1)`` at control ticks ``first_tick …
  first_tick + count − 1``, ``(count, B, n)`` (one call per block of ticks: a call per
  tick costs more than the physics of a small batch)."""
  one = lambda k, tick: jax.random.normal(jax.random.fold_in(k, tick), (n,), dtype=jnp.float32)
  ticks = first_tick + jnp.arange(count, dtype=first_tick.dtype)
  return jax.vmap(lambda t: jax.vmap(lambda k: one(k, t))(keys))(ticks)


class _Noise:
  """Load-cell noise source for ``B`` simulations."""

  def __init__(self, mode: str, keys: np.ndarray, n: int, std: np.ndarray, seed: int,
               block: int = 25):
    if mode not in NOISE_MODES:
      raise ConfigError(f"noise: {mode!r} is not one of {NOISE_MODES}")
    self.mode, self.n = mode, n
    self.off = not np.any(std != 0.0)
    if mode == "jax" and not self.off:
      cpu = jax.devices("cpu")[0]
      self.keys = jax.device_put(jnp.asarray(keys), cpu)
    self.rng = np.random.default_rng(seed)
    self.zeros = np.zeros((keys.shape[0], n))
    self.block, self.first, self.drawn = int(block), None, None

  def __call__(self, tick: int) -> np.ndarray:
    if self.off:
      return self.zeros
    if self.mode == "jax":
      first = tick - tick % self.block
      if first != self.first:
        self.first = first
        self.drawn = np.asarray(_jax_noise(self.keys, np.int32(first), self.n, self.block),
                                dtype=np.float64)
      return self.drawn[tick - first]
    return self.rng.standard_normal((self.zeros.shape[0], self.n))


# ----------------------------------------------------------------------------------------
# The closed loop, shared by the single-MjData and the Batch drivers.


class _Loop:
  """Controller state and per-step inputs of ``B`` simulations (NumPy, float64)."""

  def __init__(self, body_spec: BodySpec, law: NumpyLaw, scen: Any, spec: RolloutSpec,
               noise: _Noise):
    self.b, self.law, self.scen, self.spec, self.noise = body_spec, law, scen, spec, noise
    self.tid = np.asarray(body_spec.tendon_ids, dtype=int)
    self.qadr = np.asarray(body_spec.qpos_adr, dtype=int)
    self.vadr = np.asarray(body_spec.dof_adr, dtype=int)
    self.rec_sites = np.asarray(body_spec.record_site_ids, dtype=int)
    self.fsite, self.fbody = body_spec.force_site_id, body_spec.force_body_id
    self.commands = scen.commands
    self.l = np.array(scen.l0, dtype=np.float64)
    self.delta_l_e = np.array(scen.delta_l_e0, dtype=np.float64)
    self.tension = np.zeros_like(self.l)
    self.target = np.zeros_like(self.l)
    self.has_hand = bool(np.any(np.isfinite(scen.hand.start) & (scen.hand.start
                                                                < scen.hand.stop)))

  def start(self, ten_length: np.ndarray) -> None:
    """The load cell reads the initial state's static tension ``g(L(θ₀) − l₀)`` at tick 0."""
    self.tension = self.law.elastic_tension(ten_length[:, self.tid] - self.l)

  def reading(self, tick: int) -> np.ndarray:
    """Load-cell reading of the current tension at control tick ``tick``."""
    return self.tension + self.law.sensor_bias + self.law.sensor_noise_std * self.noise(tick)

  def control_tick(self, tick: int) -> None:
    """The low-level controller of tick ``tick``: limiter and motor target."""
    f_meas = self.reading(tick)
    l_cmd = interpolate_keyframes(self.commands, tick, self.spec.ticks_per_keyframe)
    self.delta_l_e = self.law.tension_limiter(self.delta_l_e, f_meas)
    self.target = self.law.motor_target(l_cmd, self.delta_l_e, f_meas)

  def any_hand_holds(self, t: np.ndarray) -> bool:
    return self.has_hand and bool(np.any(hand_active(self.scen.hand, t)))

  def physics_inputs(
      self, t: np.ndarray, ten_length: np.ndarray, ten_velocity: np.ndarray,
      qpos: np.ndarray, qvel: np.ndarray, site_xpos: np.ndarray, xipos: np.ndarray,
      site_vel: np.ndarray | None,
  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Muscle units and applied forces of one physics step (``simulate.physics_step``).

    Args:
      t: ``(B,)`` simulation times.
      ten_length, ten_velocity: ``(B, ntendon)`` tendon lengths and rates.
      qpos, qvel: ``(B, nq)``, ``(B, nv)``.
      site_xpos: ``(B, nsite, 3)``.
      xipos: ``(B, nbody, 3)``.
      site_vel: ``(B, 3)`` force-site velocity, or ``None`` where no hand is active.

    Returns:
      ``(muscle ctrl (B, n), joint torques (B, nj), force-body wrench (B, 6), obs)``.
    """
    law = self.law
    length = ten_length[:, self.tid]
    rate = ten_velocity[:, self.tid]
    l_new = law.motor_step(self.l, self.target, length)
    l_rate = (l_new - self.l) / law.dt
    f = law.muscle_tension(length - l_new, rate - l_rate)
    ctrl = -(f + law.path_friction(rate))
    q, qd = qpos[:, self.qadr], qvel[:, self.vadr]
    qfrc = law.joint_torque(q, qd)
    site_pos = site_xpos[:, self.fsite]
    ext = push_force(self.scen.push, t)
    if site_vel is not None:
      ext = ext + hand_force(self.scen.hand, t, site_pos, site_vel, self.spec.keyframe_period)
    ext = law.force_scale[:, None] * ext
    torque = np.cross(site_pos - xipos[:, self.fbody], ext)
    self.l, self.tension = l_new, f
    obs = dict(tension=f, theta=q, qvel=qd, tendon_length=length, l=l_new,
               site_pos=site_xpos[:, self.rec_sites], external_force=ext)
    return ctrl, qfrc, np.concatenate([ext, torque], axis=1), obs


def _contact_forces(m: mujoco.MjModel, d: mujoco.MjData, geom_ids: tuple[int, ...]
                    ) -> np.ndarray:
  """Total contact normal force on each geom of ``geom_ids`` after a step, N."""
  out = np.zeros(len(geom_ids))
  if not geom_ids or d.ncon == 0:
    return out
  res = np.zeros(6)
  ids = np.asarray(geom_ids)
  for i in range(d.ncon):
    mujoco.mj_contactForce(m, d, i, res)
    g = d.contact.geom[i]
    out += np.where((ids == g[0]) | (ids == g[1]), res[0], 0.0)
  return out


class _RecordingBuffer:
  """Keyframe-rate arrays ``(B, T, ...)``, filled keyframe by keyframe."""

  def __init__(self, batch: int, spec: RolloutSpec):
    b, n_key = spec.body, spec.n_keyframes
    n, nj = b.n_muscles, len(b.qpos_adr)
    z = lambda *s: np.zeros((batch, n_key) + s)
    self.data = dict(l=z(n), f=z(n), tension=z(n), delta_l_e=z(n), theta=z(nj), qvel=z(nj),
                     tendon_length=z(n), site_pos=z(len(b.record_site_ids), 3),
                     contact_force=z(len(b.contact_geom_ids)), external_force=z(3))

  def put(self, k: int, obs: dict[str, np.ndarray], f_rec: np.ndarray,
          delta_l_e: np.ndarray, contact: np.ndarray) -> None:
    for name, value in obs.items():
      self.data[name][:, k] = value
    self.data["f"][:, k] = f_rec
    self.data["delta_l_e"][:, k] = delta_l_e
    self.data["contact_force"][:, k] = contact

  def recording(self, squeeze: bool = False) -> Recording:
    fields = {k: (v[0] if squeeze else v) for k, v in self.data.items()}
    return Recording(**fields)


def check_c_support(body: Body, spec: RolloutSpec) -> None:
  """Raise :class:`ConfigError` naming what the C rollouts cannot step as MJX does.

  The MJX rollout (:func:`mjx_musc.sim.simulate.physics_step`) integrates with explicit Euler
  whatever the MJCF says, so the C path, which steps the MJCF's own integrator, refuses
  any other rather than silently giving another trajectory.
  """
  if spec.body != body.spec:
    raise ConfigError("spec: RolloutSpec was made for another body")
  if abs(spec.dt - float(body.mj_model.opt.timestep)) > 1e-12:
    raise ConfigError(f"spec.dt ({spec.dt}) differs from the MJCF timestep "
                      f"({body.mj_model.opt.timestep})")
  require_euler(body, "backend=c: the MJCF")


def c_model(body: Body) -> mujoco.MjModel:
  """A copy of ``body.mj_model`` for the C rollouts: auto-reset off.

  C MuJoCo resets a simulation whose state turns non-finite (``mjWARN_BADQACC``); MJX
  lets the NaN through. With the reset off, a diverging rollout records NaN on both
  backends, and the caller reports its scenario instead of averaging a restarted arm.
  """
  m = copy.deepcopy(body.mj_model)
  m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
  return m


def _batched_scenarios(scenarios: Scenario, batch: int | None) -> Any:
  """Float64 NumPy scenarios with a leading batch axis (added when ``batch`` is None)."""
  s = _np_tree(scenarios)
  if batch is None:
    return jax.tree.map(lambda x: x[None], s)
  if s.l0.shape[0] != batch:
    raise ConfigError(f"scenarios: batch axis {s.l0.shape[0]}, expected {batch}")
  return s


def reference_rollout(body: Body, params: SimParams, scenario: Scenario, spec: RolloutSpec,
                      *, noise: str = "jax", seed: int = 0, force_perturbation: float = 0.0
                      ) -> Recording:
  """One scenario stepped in C MuJoCo (``mj_step1``/muscle law/``mj_step2``), float64.

  The C counterpart of :func:`mjx_musc.sim.simulate.rollout`.

  Args:
    body: the loaded body (its ``mj_model`` is stepped).
    params: unbatched :class:`~mjx_musc.sim.params.SimParams`.
    scenario: one unbatched :class:`~mjx_musc.sim.simulate.Scenario`.
    spec: the rollout's static settings (from :func:`mjx_musc.sim.simulate.rollout_spec`).
    noise: ``"jax"`` draws the MJX rollout's load-cell noise exactly, ``"numpy"`` draws
      it from ``np.random.default_rng(seed)``.
    seed: seed of the NumPy noise and of the force perturbation.
    force_perturbation: relative random perturbation ``ε`` of the muscle actuator forces
      (each is multiplied by ``1 + ε·N(0, 1)`` every step); 0 for none. A conditioning
      check: with ``ε = 1e-9`` a well-posed scenario moves by ~1e-9, one whose dynamics
      are discontinuous (e.g. a tendon path that jumps between wrapping and not)
      by far more, and then no float32 simulation can match float64 closely.

  Returns:
    :class:`~mjx_musc.sim.simulate.Recording` of float64 NumPy arrays with leading axis ``T``.
  """
  check_c_support(body, spec)
  m = c_model(body)
  scen = _batched_scenarios(scenario, None)
  law = NumpyLaw.from_params(_batched_params(params, 1), spec)
  loop = _Loop(body.spec, law, scen, spec, _Noise(noise, scen.key, body.n_muscles,
                                                  law.sensor_noise_std, seed,
                                                  spec.ticks_per_keyframe))
  d = mujoco.MjData(m)
  d.qpos[:] = scen.qpos0[0]
  d.qvel[:] = 0.0
  if scen.mocap_pos is not None:  # the scene's objects where this scenario puts them
    d.mocap_pos[:] = scen.mocap_pos[0]
  if scen.mocap_quat is not None:
    d.mocap_quat[:] = scen.mocap_quat[0]
  mujoco.mj_fwdPosition(m, d)
  loop.start(d.ten_length[None])
  aid = np.asarray(body.spec.ctrl_ids, dtype=int)  # positions in ctrl
  out = _RecordingBuffer(1, spec)
  tpk, sub = spec.ticks_per_keyframe, spec.substeps
  site_vel = np.zeros(6)
  contact = np.zeros(len(body.spec.contact_geom_ids))
  perturb = np.random.default_rng(seed + 1)
  for k in range(spec.n_keyframes):
    for j in range(tpk):
      loop.control_tick(k * tpk + j)
      for i in range(sub):
        mujoco.mj_step1(m, d)
        t = np.asarray([((k * tpk + j) * sub + i) * spec.dt])  # as simulate.rollout
        vel = None
        if loop.any_hand_holds(t):
          mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, loop.fsite, site_vel, 0)
          vel = site_vel[3:][None].copy()
        ctrl, qfrc, wrench, obs = loop.physics_inputs(
            t, d.ten_length[None], d.ten_velocity[None], d.qpos[None], d.qvel[None],
            d.site_xpos[None], d.xipos[None], vel)
        if force_perturbation:
          ctrl = ctrl * (1.0 + force_perturbation * perturb.standard_normal(ctrl.shape))
        d.ctrl[:] = 0.0
        d.ctrl[aid] = ctrl[0]
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[loop.vadr] = qfrc[0]
        d.xfrc_applied[:] = 0.0
        d.xfrc_applied[loop.fbody] = wrench[0]
        mujoco.mj_step2(m, d)
    contact = _contact_forces(m, d, body.spec.contact_geom_ids)[None]
    out.put(k, obs, loop.reading((k + 1) * tpk), loop.delta_l_e, contact)
  return out.recording(squeeze=True)


def tension_solve(G: np.ndarray, tau: np.ndarray, f_min: np.ndarray, *, reg: float = 1e-6,
                  iterations: int = 400) -> np.ndarray:
  """:func:`mjx_musc.model.body_model.tension_solve` (FISTA, fixed iterations) for ``B``
  postures at once in float64: ``G`` ``(B, n, nj)``, ``tau`` ``(B, nj)``, ``f_min``
  ``(B,)``; returns ``(B, n)`` tensions."""
  lip = 2.0 * (np.sum(G * G, axis=(1, 2)) + reg)[:, None]
  fm = f_min[:, None]
  f = np.broadcast_to(fm + 10.0, G.shape[:2]).copy()
  y, t = f.copy(), 1.0
  Gt = np.swapaxes(G, 1, 2)
  for _ in range(iterations):
    r = tau + np.einsum("bjn,bn->bj", Gt, y)
    grad = 2.0 * np.einsum("bnj,bj->bn", G, r) + 2.0 * reg * y
    f_next = np.maximum(y - grad / lip, fm)
    t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
    y = f_next + ((t - 1.0) / t_next) * (f_next - f)
    f, t = f_next, t_next
  return f


def exact_posture_commands(body: Body, params: SimParams, thetas: np.ndarray,
                           f_mins: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """:func:`mjx_musc.model.scenarios.batch_posture_commands` (exact-model CTRL of held
  postures) in C MuJoCo and NumPy, float64: no XLA program to compile (the JAX one
  takes ~20 s to compile on a 2-core CPU, more than its 4 608 postures' C cost).

  Per posture: ``L(θ)`` and the moment arms ``∂L/∂θ`` (``ten_J``) from ``mj_tendon``,
  the holding torque ``τ(θ)`` from ``mj_inverse`` at rest, the tensions by
  :func:`tension_solve` with ``G = ∂L/∂θ`` (``h_l``'s θ-derivative), then
  ``l0 = L(θ) − g⁻¹(f_ref)`` and ``l_cmd = l0 + l_comp(f_ref)``.

  Args:
    params: unbatched nominal parameters (muscle constants, ``K``, ``f_bias``).
    thetas: ``(B, n_joints)`` postures, rad.
    f_mins: ``(B,)`` co-contraction levels, N.

  Returns:
    ``(l_cmd, l0, f_ref)``, each ``(B, n)`` float64.
  """
  p = _np_tree(params)
  m = body.mj_model
  d = mujoco.MjData(m)
  ids, dofs = np.asarray(body.spec.tendon_ids), np.asarray(body.spec.dof_adr)
  qadr = np.asarray(body.spec.qpos_adr)
  thetas = np.asarray(thetas, np.float64)
  n_pos = thetas.shape[0]
  L = np.empty((n_pos, len(ids)))
  G = np.empty((n_pos, len(ids), len(dofs)))
  tau = np.empty((n_pos, len(dofs)))
  dense = np.empty((m.ntendon, m.nv))
  for i, th in enumerate(thetas):
    d.qpos[:] = m.qpos0
    d.qpos[qadr] = th
    d.qvel[:] = 0.0
    d.qacc[:] = 0.0
    mujoco.mj_inverse(m, d)  # kinematics, tendons and the torque that holds the posture
    mujoco.mju_sparse2dense(dense, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    L[i] = d.ten_length[ids]
    G[i] = dense[ids][:, dofs]
    tau[i] = d.qfrc_inverse[dofs]
  f_ref = tension_solve(G, tau, np.broadcast_to(np.asarray(f_mins, np.float64), (n_pos,)))
  l0 = L - elongation_at_tension(f_ref, p.muscle)
  l_cmd = l0 - (f_ref - p.stiffness.f_bias) / p.stiffness.stiffness
  return l_cmd, l0, f_ref


def path_lengths(body: Body, theta: np.ndarray) -> np.ndarray:
  """C MuJoCo's muscle path lengths ``L(θ)`` at joint angles ``θ``, float64.

  The oracle of the tendon-path check (:func:`mjx_musc.report.sanity.tendon_path_check`):
  ``mj_kinematics`` and ``mj_tendon`` per posture, the body's other coordinates at
  ``qpos0`` (as :func:`mjx_musc.model.scenarios.full_qpos`).

  Args:
    theta: ``(..., n_joints)`` rad; rows with a non-finite angle give NaN.

  Returns:
    ``(..., n)`` m, the muscles in ``body.spec.tendon_ids`` order.
  """
  m = body.mj_model
  d = mujoco.MjData(m)
  ids, qadr = np.asarray(body.spec.tendon_ids), np.asarray(body.spec.qpos_adr)
  th = np.asarray(theta, np.float64)
  flat = th.reshape(-1, th.shape[-1])
  out = np.full((flat.shape[0], len(ids)), np.nan)
  for i in np.nonzero(np.isfinite(flat).all(-1))[0]:
    d.qpos[:] = m.qpos0
    d.qpos[qadr] = flat[i]
    mujoco.mj_kinematics(m, d)
    mujoco.mj_tendon(m, d)
    out[i] = d.ten_length[ids]
  return out.reshape(th.shape[:-1] + (len(ids),))


class BatchReference:
  """The muscle-unit law and controller over a persistent ``mujoco.batch.Batch``.

  ``B`` simulations of the body on ``nthread`` threads. With the compiled law
  (``law="compiled"``, the default where it builds) each keyframe is one
  ``Batch.step(nstep=ticks_per_keyframe × substeps)`` and the law runs inside every
  ``mj_step`` as ``mjcb_control`` (after the position and velocity stages, as
  ``mj_step1`` → law → ``mj_step2``); the simulation index is the model's last userdata
  slot. With ``law="numpy"`` one physics step per call
  (``step(stage=mjSTAGE_VEL)``, so the path lengths and rates of the next step are
  current when the controller reads them, at no extra cost), the law vectorised in
  NumPy over all simulations (``(B, n)`` arrays) between calls, writing ``ctrl``,
  ``qfrc_applied`` and ``xfrc_applied`` through ``bind()``.

  Build it once per batch size (it allocates one ``MjData`` per simulation) and call
  :meth:`rollout` as often as needed.

  Attributes:
    body: the body.
    nsim: number of simulations ``B``.
    batch: the underlying ``mujoco.batch.Batch``.
  """

  def __init__(self, body: Body, nsim: int, *, nthread: int = 0, noise: str = "jax",
               seed: int = 0, law: str = "auto"):
    """Allocate the batch.

    Args:
      body: the loaded body.
      nsim: number of simulations ``B`` (the scenarios' batch size).
      nthread: threads of the batch; 0 takes every CPU.
      noise: ``"jax"`` (the MJX rollout's load-cell noise exactly) or ``"numpy"``.
      seed: seed of the NumPy noise.
      law: where the muscle law runs: ``"compiled"`` (:mod:`mjx_musc.sim.compiled_law`,
        inside ``mj_step``), ``"numpy"`` (in Python between steps) or ``"auto"``
        (compiled where a C compiler built it, else NumPy; the reason is in
        :attr:`law_note`).
    """
    if noise not in NOISE_MODES:
      raise ConfigError(f"noise: {noise!r} is not one of {NOISE_MODES}")
    if law not in LAW_MODES:
      raise ConfigError(f"law: {law!r} is not one of {LAW_MODES}")
    if nsim < 1:
      raise ConfigError(f"nsim must be >= 1, got {nsim}")
    self.body, self.nsim, self.noise, self.seed = body, int(nsim), noise, seed
    self.model = c_model(body)
    self._lib, self.law_note = (None, "the NumPy law was asked for") if law == "numpy" \
        else compiled_law.load()
    if self._lib is not None and self.model.nuserdata < 1:
      self._lib, self.law_note = None, ("the model has no userdata slot for the simulation "
                                        "index (bodies from load_body have one)")
    if law == "compiled" and self._lib is None:
      raise ConfigError(f"law='compiled': the compiled muscle law is not available: "
                        f"{self.law_note}")
    #: ``"compiled"`` or ``"numpy"``: where this batch's muscle law runs.
    self.law = "compiled" if self._lib is not None else "numpy"
    self.batch = mj_batch.Batch(self.model, self.nsim, nthread=nthread, persistent=True)
    bd = self.batch.bind
    mocap = ("mocap_pos", "mocap_quat") if self.model.nmocap else ()
    user = ("userdata",) if self.model.nuserdata else ()
    self._state = {name: bd(name) for name in
                   ("time", "qpos", "qvel", "ctrl", "qfrc_applied", "xfrc_applied") + mocap
                   + user}
    self._mocap0 = mocap_poses(body)  # the model's own object poses, in mocap order
    self._out = {name: bd(name) for name in
                 ("ten_length", "ten_velocity", "site_xpos", "xipos", "cvel", "subtree_com")}

  @property
  def nthread(self) -> int:
    return self.batch.nthread

  def _site_velocity(self, loop: _Loop) -> np.ndarray:
    """World linear velocity of the force site from ``cvel`` (as ``mj_objectVelocity``)."""
    root = int(self.model.body_rootid[loop.fbody])
    cvel = self._out["cvel"][:, loop.fbody]
    offset = self._out["site_xpos"][:, loop.fsite] - self._out["subtree_com"][:, root]
    return cvel[:, 3:] - np.cross(offset, cvel[:, :3])

  def rollout(self, params: SimParams, scenarios: Scenario, spec: RolloutSpec) -> Recording:
    """Run the ``B`` scenarios; the C counterpart of :func:`mjx_musc.sim.simulate.batch_rollout`.

    Args:
      params: :class:`~mjx_musc.sim.params.SimParams` with a leading batch axis ``B``
        (or unbatched, shared by all simulations).
      scenarios: :class:`~mjx_musc.sim.simulate.Scenario` with a leading batch axis ``B``.
      spec: the rollout's static settings.

    Returns:
      :class:`~mjx_musc.sim.simulate.Recording` of float64 NumPy arrays ``(B, T, ...)``.
    """
    body, bt = self.body, self.batch
    check_c_support(body, spec)
    scen = _batched_scenarios(scenarios, self.nsim)
    law = NumpyLaw.from_params(_batched_params(params, self.nsim), spec)
    loop = _Loop(body.spec, law, scen, spec, _Noise(self.noise, scen.key, body.n_muscles,
                                                    law.sensor_noise_std, self.seed,
                                                    spec.ticks_per_keyframe))
    st, o = self._state, self._out
    bt.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    st["qpos"][:] = scen.qpos0
    st["qvel"][:] = 0.0
    st["time"][:] = 0.0
    for name in ("ctrl", "qfrc_applied", "xfrc_applied"):
      st[name][:] = 0.0
    if self.model.nmocap:  # the scenario's object poses, else the model's
      st["mocap_pos"][:] = self._mocap0[0] if scen.mocap_pos is None else scen.mocap_pos
      st["mocap_quat"][:] = self._mocap0[1] if scen.mocap_quat is None else scen.mocap_quat
    bt.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
    loop.start(o["ten_length"])
    if self._lib is not None:
      return self._rollout_compiled(loop, spec)
    aid = np.asarray(body.spec.ctrl_ids, dtype=int)  # positions in ctrl
    geoms = body.spec.contact_geom_ids
    out = _RecordingBuffer(self.nsim, spec)
    tpk, sub = spec.ticks_per_keyframe, spec.substeps
    contact = np.zeros((self.nsim, len(geoms)))
    d = mujoco.MjData(self.model) if geoms else None  # to read contacts into
    ctrl_view, qfrc_view = st["ctrl"], st["qfrc_applied"]
    xfrc_body = st["xfrc_applied"][:, loop.fbody]
    for k in range(spec.n_keyframes):
      for j in range(tpk):
        loop.control_tick(k * tpk + j)
        for s in range(sub):
          t = np.full(self.nsim, ((k * tpk + j) * sub + s) * spec.dt)  # as simulate.rollout
          vel = self._site_velocity(loop) if loop.any_hand_holds(t) else None
          ctrl, qfrc, wrench, obs = loop.physics_inputs(
              t, o["ten_length"], o["ten_velocity"], st["qpos"], st["qvel"],
              o["site_xpos"], o["xipos"], vel)
          ctrl_view[:, aid] = ctrl
          qfrc_view[:, loop.vadr] = qfrc
          xfrc_body[:] = wrench
          if geoms and j == tpk - 1 and s == sub - 1:
            bt.step(stage=mujoco.mjtStage.mjSTAGE_NONE)
            self._contacts(contact, d)
            bt.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
          else:
            bt.step(stage=mujoco.mjtStage.mjSTAGE_VEL)
      out.put(k, obs, loop.reading((k + 1) * tpk), loop.delta_l_e, contact)
    return out.recording()

  def _contacts(self, contact: np.ndarray, d: mujoco.MjData) -> None:
    """Each simulation's contact normal forces of its last step, into ``contact``."""
    for i in range(self.nsim):
      self.batch.get_data(i, d)
      contact[i] = _contact_forces(self.model, d, self.body.spec.contact_geom_ids)

  def _rollout_compiled(self, loop: _Loop, spec: RolloutSpec) -> Recording:
    """The rollout with the law inside ``mj_step`` (:mod:`mjx_musc.sim.compiled_law`):
    one ``Batch.step`` of ``ticks_per_keyframe × substeps`` physics steps per keyframe;
    the same operations as the NumPy loop of :meth:`rollout`."""
    bt, model = self.batch, self.model
    self._state["userdata"][:, -1] = np.arange(self.nsim)
    ctx = compiled_law.LawContext(
        loop.law, loop.scen, self.body.spec, spec,
        force_root=int(model.body_rootid[loop.fbody]), nuserdata=int(model.nuserdata),
        l0=loop.l, delta_l_e0=loop.delta_l_e, tension0=loop.tension)
    geoms = self.body.spec.contact_geom_ids
    out = _RecordingBuffer(self.nsim, spec)
    tpk = spec.ticks_per_keyframe
    contact = np.zeros((self.nsim, len(geoms)))
    d = mujoco.MjData(model) if geoms else None  # to read contacts into
    with compiled_law.installed(self._lib, ctx):
      for k in range(spec.n_keyframes):
        first = k * tpk
        ctx.set_noise(np.stack([loop.noise(first + j) for j in range(tpk)]), first)
        bt.step(nstep=tpk * spec.substeps, stage=mujoco.mjtStage.mjSTAGE_NONE)
        if np.any(ctx.error):
          raise RuntimeError(f"compiled muscle law: bad noise block in keyframe {k} "
                             f"(simulations {np.nonzero(ctx.error)[0][:5].tolist()})")
        if geoms:
          self._contacts(contact, d)
        loop.tension = ctx.tension  # the load cell reads the last step's tension
        out.put(k, ctx.obs, loop.reading((k + 1) * tpk), ctx.delta_l_e, contact)
    return out.recording()
