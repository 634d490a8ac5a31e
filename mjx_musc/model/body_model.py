"""The robot's body model (:class:`BodyModel`), the exact one, and the tension solve of CTRL.

The nominal body gives ``h_l(θ, f) = L(θ) − g⁻¹(f)`` exactly (docs/design.md §4: ``h_1(θ) = L(θ)``
and the hardware elongation ``h_2(θ, f) = −g⁻¹(f) ≤ 0``), the muscle Jacobian
``G = ∂h_l/∂θ = ∂L/∂θ`` and the gravity-compensation torque ``τ(θ)`` by MJX inverse
dynamics at rest. The learned MAE (:mod:`mjx_musc.model.mae`) provides the same ``h_l``
signature, so :func:`tension_solve` and :func:`ctrl_solution` work with either.

A :class:`BodyModel` is a pytree: its class (the kind: :class:`ExactBodyModel`,
:class:`mjx_musc.model.mae.MAEBodyModel`) and CTRL's settings are static, its nominal
body, constants and weights are traced data, so jitted functions take the model as an
ordinary argument and equal models (an equal body loaded again) share their programs.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_musc import batching
from mjx_musc.schema import check_nonneg, check_positive
from mjx_musc.sim import control, muscle
from mjx_musc.sim.body import Body
from mjx_musc.sim.params import SimParams


@dataclasses.dataclass
class CtrlSolveConfig:
  """CTRL's tension solve (:func:`mjx_musc.model.body_model.tension_solve`).

  Attributes:
    f_min: lower tension bound, N.
    iterations: projected-gradient iterations.
    reg: ``λ`` of ``‖f‖²``, (N·m)²/N². Small, so that ``f_ref`` balances the gravity
      torque: an unbalanced remainder moves the arm off ``θ_ref`` without any push, and
      the muscle-based methods then compensate that tension difference too.
  """

  f_min: float = 20.0
  iterations: int = 400
  reg: float = 1.0e-8


def check_ctrl_solve(c: CtrlSolveConfig, where: str) -> None:
  """Range checks of CTRL's tension solve."""
  check_nonneg(f"{where}.f_min", c.f_min)
  check_positive(f"{where}.iterations", c.iterations)
  check_nonneg(f"{where}.reg", c.reg)


Array = jax.Array
HL = Callable[[Array, Array], Array]  # h_l(θ, f) -> l
#: Postures per call of a body model's batched CTRL (:meth:`BodyModel.ctrl`).
CTRL_CHUNK = 1024


def _with_joints(body: Body, d: mjx.Data, theta: Array) -> mjx.Data:
  return d.replace(qpos=d.qpos.at[np.asarray(body.spec.qpos_adr)].set(theta))


def tendon_lengths_and_moments(body: Body, theta: Array) -> tuple[Array, Array]:
  """Muscle path lengths ``L(θ)`` and MJX's analytic moment arms ``∂L/∂θ``.

  Args:
    body: the body (1-dof joints: the columns are the joints' dofs).
    theta: ``(n_joints,)`` joint angles, rad.

  Returns:
    ``(L (n,) m, ∂L/∂θ (n, n_joints) m/rad)``.
  """
  m = body.mjx_model
  d = _with_joints(body, mjx.make_data(m), theta)
  d = mjx.kinematics(m, d)
  d = mjx.com_pos(m, d)  # the moment arms need the dof axes (cdof)
  d = mjx.tendon(m, d)
  ids = np.asarray(body.spec.tendon_ids)
  return d.ten_length[ids], d._impl.ten_J[ids][:, np.asarray(body.spec.dof_adr)]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def tendon_lengths(body: Body, theta: Array) -> Array:
  """Muscle path lengths ``L(θ)``, m, ``(n,)`` for joint angles ``θ`` ``(n_joints,)``.

  Its derivative is MJX's analytic moment-arm matrix (``ten_J``), not autodiff through
  the wrapping geometry: at ≈ 0.5 % of random postures of the default arm a wrapped
  path sits at a wrap/no-wrap switch, where ``L`` has a cusp or a jump and autodiff
  through MJX's sphere/cylinder wrap returns NaN/inf (which poisoned the tension solve
  of those postures); ``ten_J`` is finite there and equals central differences wherever
  ``L`` is smooth.
  """
  return tendon_lengths_and_moments(body, theta)[0]


@tendon_lengths.defjvp
def _tendon_lengths_jvp(body: Body, primals: tuple[Array], tangents: tuple[Array]
                        ) -> tuple[Array, Array]:
  (theta,), (dtheta,) = primals, tangents
  L, J = tendon_lengths_and_moments(body, theta)
  return L, J @ dtheta


def gravity_torque(body: Body, theta: Array) -> Array:
  """Gravity-compensation torque ``τ(θ)`` by MJX inverse dynamics at rest, N·m.

  ``τ`` is the joint torque that holds the posture (``q̇ = q̈ = 0``); muscles supply
  ``−Gᵀf``, so a balanced posture has ``τ + Gᵀf = 0``.
  """
  m = body.mjx_model
  d = _with_joints(body, mjx.make_data(m), theta)
  dofs = np.asarray(body.spec.dof_adr)
  if body.spec.rest_torque_is_gravity:
    # The same number as inverse dynamics (nothing to subtract from the bias force here),
    # without its collision and constraint pipeline: a third of the trace and compile
    # time of every CTRL program.
    d = mjx.com_vel(m, mjx.com_pos(m, mjx.kinematics(m, d)))
    return mjx.rne(m, d).qfrc_bias[dofs]
  return mjx.inverse(m, d).qfrc_inverse[dofs]


def analytic_h_l(body: Body, params: SimParams) -> HL:
  """The exact ``h_l(θ, f) = L(θ) − g⁻¹(f)`` of the nominal body (leading axes batched,
  like :func:`mjx_musc.model.mae.h_l`)."""
  @functools.partial(jnp.vectorize, signature="(j),(n)->(n)")
  def h_l(theta: Array, f: Array) -> Array:
    return tendon_lengths(body, theta) - muscle.elongation_at_tension(f, params.muscle)
  return h_l


def analytic_h_theta(body: Body, params: SimParams, *, iterations: int = 10,
                     starts: int = 5, damping: float = 1e-8) -> Callable[[Array, Array], Array]:
  """EST of the exact body: ``h_θ(f, l)``, the posture whose lengths match ``l`` at ``f``.

  Solves ``min_θ ‖L(θ) − g⁻¹(f) − l‖²`` by damped Gauss–Newton with the analytic moment
  arms, ``θ ← θ − (JᵀJ + μI)⁻¹ Jᵀ r``, a fixed number of iterations from ``starts``
  fixed postures (the centre of the posture range and Halton points in it; the wrapping
  makes the problem non-convex, one start can stall at a path's wrap switch), keeping the
  smallest residual. jit/vmap-friendly; leading axes of ``f``, ``l`` are batched. The
  counterpart of :func:`mjx_musc.model.mae.h_theta` for the nominal model.

  Args:
    body: the body.
    params: its elastic constants (``g⁻¹``).
    iterations: Gauss–Newton steps per start.
    starts: starting postures (≥ 1).
    damping: ``μ``, m²/rad².
  """
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  primes = [p for p in range(2, 1000) if all(p % q for q in range(2, int(p ** 0.5) + 1))]
  primes = primes[: lo.shape[0]]

  def halton(i: int, b: int) -> float:
    x, frac = 0.0, 1.0 / b
    while i:
      x, i, frac = x + frac * (i % b), i // b, frac / b
    return x

  unit = np.array([[0.5] * lo.shape[0]] + [[halton(k, b) for b in primes]
                                           for k in range(1, starts)], np.float32)
  theta0 = jnp.asarray(lo + (hi - lo) * unit, jnp.float32)  # (starts, n_joints)

  def solve(target: Array, theta: Array) -> tuple[Array, Array]:
    # iterations + 1 evaluations of L, J: the last one only for the final posture's cost
    # (its step is dropped), so the MJX geometry is traced once, inside the loop (a
    # second copy after it cost about a third of the terms program's compile, §6.8).
    def step(carry, _):
      theta, _, _ = carry
      L, J = tendon_lengths_and_moments(body, theta)
      H = J.T @ J + damping * jnp.eye(theta.shape[0])
      r = L - target
      return (theta - jnp.linalg.solve(H, J.T @ r), theta, jnp.sum(r ** 2)), None

    zero = jnp.zeros((), theta.dtype)
    (_, theta, cost), _ = jax.lax.scan(step, (theta, theta, zero), None,
                                       length=iterations + 1)
    return theta, cost

  def one(f: Array, l: Array) -> Array:
    target = l + muscle.elongation_at_tension(f, params.muscle)
    thetas, cost = jax.vmap(lambda t0: solve(target, t0))(theta0)
    cost = jnp.where(jnp.isfinite(cost), cost, jnp.inf)  # argmin would pick a NaN
    return thetas[jnp.argmin(cost)]

  def h_theta(f: Array, l: Array) -> Array:
    f, l = jnp.asarray(f, jnp.float32), jnp.asarray(l, jnp.float32)
    lead = f.shape[:-1]
    out = jax.vmap(one)(f.reshape(-1, f.shape[-1]), l.reshape(-1, l.shape[-1]))
    return out.reshape(lead + (lo.shape[0],))

  return h_theta


def muscle_jacobian(h_l: HL, theta: Array, f: Array) -> Array:
  """Muscle Jacobian ``G = ∂h_l/∂θ`` by forward-mode autodiff, ``(n, n_joints)``."""
  return jax.jacfwd(h_l, argnums=0)(theta, f)


def tension_solve(G: Array, tau: Array, *, f_min: float | Array = 20.0, reg: float = 1e-6,
                  iterations: int = 400, f_init: Array | None = None) -> Array:
  """Projected accelerated gradient (FISTA) for the muscle tensions of a posture.

  Minimises ``‖τ + Gᵀf‖² + λ‖f‖²`` over ``f ≥ f_min`` with a fixed iteration count
  (jit- and vmap-friendly). The step is ``1/Lip`` with ``Lip = 2(‖G‖_F² + λ)``, a bound
  on the Hessian's largest eigenvalue.

  Args:
    G: ``(n, n_joints)`` muscle Jacobian (``−Gᵀ`` maps tensions to joint torques).
    tau: ``(n_joints,)`` torque the muscles must supply, N·m.
    f_min: lower bound on every tension, N.
    reg: ``λ``, (N·m)²/N², prefers low co-contraction.
    iterations: fixed number of projected steps.
    f_init: starting tensions, default ``f_min`` + 10 N.

  Returns:
    ``(n,)`` tensions, N.
  """
  n = G.shape[0]
  lip = 2.0 * (jnp.sum(G * G) + reg)
  f0 = jnp.full((n,), f_min + 10.0) if f_init is None else f_init

  def grad(f):
    return 2.0 * (G @ (tau + G.T @ f)) + 2.0 * reg * f

  def body_fn(k, state):
    f, y, t = state
    f_next = jnp.maximum(y - grad(y) / lip, f_min)
    t_next = 0.5 * (1.0 + jnp.sqrt(1.0 + 4.0 * t * t))
    y_next = f_next + ((t - 1.0) / t_next) * (f_next - f)
    return f_next, y_next, t_next

  f, _, _ = jax.lax.fori_loop(0, iterations, body_fn, (f0, f0, jnp.asarray(1.0)))
  return f


@struct.dataclass
class CtrlSolution:
  """CTRL's output for one target (add a leading axis when vmapped).

  Attributes:
    l_ref: ``(n,)`` muscle-length commands ``h_l(θ_ref, f_ref) + l_comp(f_ref)``, m.
    f_ref: ``(n,)`` tensions of the solve, N (``≥ f_min``).
    tau: ``(n_joints,)`` gravity-compensation torque ``τ(θ_ref)`` of the nominal body, N·m.
    G: ``(n, n_joints)`` the body model's muscle Jacobian ``∂h_l/∂θ`` used by the solve.
    residual: ``(n_joints,)`` ``τ + Gᵀ f_ref``, N·m (0 when the muscles balance ``τ``).
  """

  l_ref: Array
  f_ref: Array
  tau: Array
  G: Array
  residual: Array


def ctrl_solution(body: Body, params: SimParams, h_l: HL, theta: Array, *, f_min: float = 20.0,
                  reg: float = 1e-6, iterations: int = 400) -> CtrlSolution:
  """CTRL: ``θ_ref → (l_ref, f_ref)`` with ``l_ref = h_l(θ_ref, f_ref) + l_comp(f_ref)``.

  ``τ(θ_ref)`` from the nominal body (:func:`gravity_torque`), ``G = ∂h_l/∂θ`` at
  ``f = f_min + 10 N``, then :func:`tension_solve`.

  Args:
    body: the nominal body (for the gravity torque).
    params: gives the stiffness-control constants ``K``, ``f_bias``.
    h_l: the body model's ``h_l`` (exact: :func:`analytic_h_l`; learned:
      :func:`mjx_musc.model.mae.h_l`).
    theta: ``(n_joints,)`` target joint angles, rad.
    f_min, reg, iterations: of :func:`tension_solve`.

  Returns:
    The :class:`CtrlSolution`.
  """
  tau = gravity_torque(body, theta)
  f_guess = jnp.full((body.n_muscles,), f_min + 10.0)
  G = muscle_jacobian(h_l, theta, f_guess)
  f_ref = tension_solve(G, tau, f_min=f_min, reg=reg, iterations=iterations)
  l_ref = h_l(theta, f_ref) + control.stiffness_compensation(f_ref, params.stiffness)
  return CtrlSolution(l_ref=l_ref, f_ref=f_ref, tau=tau, G=G, residual=tau + G.T @ f_ref)


def ctrl(body: Body, params: SimParams, h_l: HL, theta: Array, *, f_min: float = 20.0,
         reg: float = 1e-6, iterations: int = 400) -> tuple[Array, Array]:
  """``(l_ref, f_ref)`` of :func:`ctrl_solution` (same arguments)."""
  sol = ctrl_solution(body, params, h_l, theta, f_min=f_min, reg=reg, iterations=iterations)
  return sol.l_ref, sol.f_ref


# ------------------------------------------------------------------------ the body model


@dataclasses.dataclass(frozen=True)
class CtrlSettings:
  """Static settings of CTRL's tension solve (hashed by value under ``jit``).

  Attributes:
    f_min: lower bound on every tension, N.
    reg: ``λ`` of :func:`tension_solve`.
    iterations: the solve's fixed iteration count.
  """

  f_min: float = 20.0
  reg: float = 1e-6
  iterations: int = 400


@struct.dataclass
class BodyModel:
  """What the robot knows of its body: ``h_l``, EST ``h_θ`` and batched CTRL (a pytree).

  The class is the kind (static; subclasses give ``h_l`` and ``h_theta``), ``settings``
  are static, every array of ``body`` (its MJX model), ``nominal`` and a subclass's
  weights is traced: jitted programs take the model as an argument, so models of equal
  kind, settings and body spec share one program whatever their values.

  Attributes:
    body: the nominal body: ``τ(θ)`` of CTRL (and ``L(θ)`` of the exact model).
    nominal: the robot's nominal constants: CTRL's stiffness-control constants ``K``,
      ``f_bias`` (:attr:`stiffness`) and the exact model's elastic elements.
    settings: CTRL's tension-solve settings.
  """

  body: Body
  nominal: SimParams
  settings: CtrlSettings = struct.field(pytree_node=False)

  kind: ClassVar[str] = "abstract"

  @property
  def stiffness(self) -> control.StiffnessControlParams:
    """The stiffness-control constants inside CTRL's ``l_ref = h_l(θ, f_ref) + l_comp(f_ref)``
    (:func:`mjx_musc.protocol.teaching.retarget_commands` moves commands to others)."""
    return self.nominal.stiffness

  def h_l(self, theta: Array, f: Array) -> Array:
    """``h_l(θ, f) → l`` (leading axes batched)."""
    raise NotImplementedError

  def h_theta(self, f: Array, l: Array) -> Array:
    """EST, ``h_θ(f, l) → θ`` (leading axes batched)."""
    raise NotImplementedError

  def est_sequence(self, f: Array, l: Array) -> Array:
    """EST of recorded sequences ``(..., T, n)`` → ``(..., T, n_joints)``: the
    compensation terms' ``θ_est``. A body model that reads the recent motion (a history
    MAE, :meth:`mjx_musc.model.mae.MAEBodyModel.est_sequence`) takes the keyframe axis
    ``T`` as time; here :meth:`h_theta` of every keyframe."""
    return self.h_theta(f, l)

  def ctrl_one(self, theta: Array) -> CtrlSolution:
    """CTRL of one target ``(n_joints,)``: :func:`ctrl_solution` through :meth:`h_l`."""
    s = self.settings
    return ctrl_solution(self.body, self.nominal, self.h_l, theta, f_min=s.f_min, reg=s.reg,
                         iterations=s.iterations)

  def ctrl(self, thetas: Array) -> CtrlSolution:
    """CTRL of ``(P, n_joints)`` targets → :class:`CtrlSolution` with leading axis ``P``
    (one compiled program per kind, settings and body spec, in chunks of
    :data:`CTRL_CHUNK`)."""
    # Targets from the host and from the device (θ_est), and models whose arrays came
    # from either, share one program (committed arguments lower another module).
    model, thetas = batching.uncommitted((self, jnp.asarray(thetas, jnp.float32)))
    fn = lambda th: _ctrl_chunk(model, th)
    return batching.map_chunks(fn, thetas, chunk=CTRL_CHUNK)


@jax.jit
def _ctrl_chunk(model: BodyModel, thetas: Array) -> CtrlSolution:
  return jax.vmap(model.ctrl_one)(thetas)


@struct.dataclass
class ExactBodyModel(BodyModel):
  """The exact nominal body: ``h_l = L(θ) − g⁻¹(f)`` (:func:`analytic_h_l`), EST by
  :func:`analytic_h_theta`."""

  kind: ClassVar[str] = "exact"

  def h_l(self, theta: Array, f: Array) -> Array:
    return analytic_h_l(self.body, self.nominal)(theta, f)

  def h_theta(self, f: Array, l: Array) -> Array:
    return analytic_h_theta(self.body, self.nominal)(f, l)


def exact_body_model(body: Body, nominal: SimParams, *, f_min: float = 20.0, reg: float = 1e-6,
                     iterations: int = 400) -> ExactBodyModel:
  """The exact nominal body as the robot's model, CTRL through the analytic ``h_l``."""
  return ExactBodyModel(body=body, nominal=nominal,
                        settings=CtrlSettings(f_min=f_min, reg=reg, iterations=iterations))
