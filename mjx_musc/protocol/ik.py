"""Inverse kinematics: Cartesian site paths to joint-angle keyframes ``θ_ref`` (paper §IV-C/D).

Damped least squares through MJX kinematics, jitted, one target after the other (each
solve starts from the previous solution, so a path gives a smooth joint trajectory):

``Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e + α (I − Jᵀ (J Jᵀ + λ² I)⁻¹ J)(θ_rest − θ)``

with ``e`` the weighted stacked position errors of one or more sites, ``J`` their
Jacobian ``∂p/∂θ`` (forward-mode autodiff of :func:`mujoco.mjx.kinematics`), ``λ`` the
damping and the second term pulling the redundant joints toward a rest posture in the
Jacobian's null space. Joint angles stay inside the body's posture range (the range the
body model is trained on). A target the solve cannot reach within ``tolerance`` is
reported (:func:`check_reachable`), never silently clipped.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_musc.model import scenarios
from mjx_musc.sim.body import Body, names_of, site_names_for_people, unknown_name
from mjx_musc.errors import ConfigError

Array = jax.Array


@struct.dataclass
class IKResult:
  """Joint angles for a path of site targets.

  Attributes:
    theta: ``(K, n_joints)`` joint angles, rad.
    target: ``(K, S, 3)`` the targets, m.
    position: ``(K, S, 3)`` the sites' positions at ``theta``, m.
    error: ``(K, S)`` distance of each site to its target, m.
  """

  theta: Array
  target: Array
  position: Array
  error: Array


def site_ids(body: Body, sites: Sequence[str], field: str = "ik.sites") -> tuple[int, ...]:
  """Site ids of ``sites`` in ``body`` (a :class:`ConfigError` naming ``field`` if unknown)."""
  names = names_of(body.mj_model, mujoco.mjtObj.mjOBJ_SITE)
  out = []
  for s in sites:
    if s not in names:
      raise unknown_name(field, "site", s, site_names_for_people(body.mj_model))
    out.append(names.index(s))
  return tuple(out)


def site_positions(body: Body, theta: Array, sites: tuple[int, ...]) -> Array:
  """``(S, 3)`` world positions of ``sites`` at joint angles ``theta`` ``(n_joints,)``, m."""
  d = mjx.make_data(body.mjx_model).replace(qpos=scenarios.full_qpos(body, theta))
  d = mjx.kinematics(body.mjx_model, d)
  return d.site_xpos[np.asarray(sites)]


@functools.partial(jax.jit, static_argnames=("sites",))
def _solve_path(body: Body, targets: Array, iterations: Array, theta0: Array, theta_rest: Array,
                weights: Array, damping: Array, rest_gain: Array, *, sites: tuple[int, ...]
                ) -> IKResult:
  """``iterations`` ``(K,)``: Gauss–Newton steps at each target (traced: one program for any
  counts of the same ``K``)."""
  lo = jnp.asarray(body.spec.posture_low, jnp.float32)
  hi = jnp.asarray(body.spec.posture_high, jnp.float32)
  pos = lambda th: site_positions(body, th, sites)
  w = jnp.repeat(weights, 3)
  nj = theta0.shape[0]

  def step(theta: Array, target: Array) -> tuple[Array, None]:
    e = w * (target - pos(theta)).reshape(-1)
    J = w[:, None] * jax.jacfwd(pos)(theta).reshape(-1, nj)
    A = J @ J.T + damping ** 2 * jnp.eye(J.shape[0])
    dq = J.T @ jnp.linalg.solve(A, e)
    null = jnp.eye(nj) - J.T @ jnp.linalg.solve(A, J)
    dq = dq + rest_gain * null @ (theta_rest - theta)
    return jnp.clip(theta + dq, lo, hi), None

  def solve_one(theta: Array, point: tuple[Array, Array]) -> tuple[Array, tuple[Array, Array]]:
    target, n_iter = point
    theta = jax.lax.fori_loop(0, n_iter, lambda _, th: step(th, target)[0], theta)
    return theta, (theta, pos(theta))

  _, (theta, position) = jax.lax.scan(solve_one, theta0, (targets, iterations))
  return IKResult(theta=theta, target=targets, position=position,
                  error=jnp.linalg.norm(position - targets, axis=-1))


def solve_ik(body: Body, targets: Array, *, sites: Sequence[str],
             weights: Sequence[float] | None = None, theta_init: Array | None = None,
             theta_rest: Array | None = None, damping: float = 0.02,
             rest_gain: float = 0.05, iterations: int = 60,
             first_iterations: int | None = None) -> IKResult:
  """Joint angles that put ``sites`` on ``targets``, one target set after the other.

  Args:
    body: the body (its kinematics and posture range).
    targets: ``(K, S, 3)`` world positions of the ``S`` sites at each of ``K`` points, m.
    sites: the site names, ``S`` of them (e.g. ``["pen_tip", "hand"]`` to hold a pen
      normal to a board: the tip on the board, the hand behind it).
    weights: ``(S,)`` weight of each site's error (default 1 each).
    theta_init: ``(n_joints,)`` start of the first solve (default ``theta_rest``).
    theta_rest: ``(n_joints,)`` rest posture of the null-space term (default: the middle
      of the posture range).
    damping: ``λ``, m (damped least squares: bounded steps near singularities).
    rest_gain: ``α`` of the null-space pull toward ``theta_rest``, per iteration.
    iterations: Gauss–Newton iterations per target.
    first_iterations: iterations at the first target instead (e.g. more, to converge from
      the rest posture before following the path); default ``iterations``.

  Returns:
    The :class:`IKResult`.
  """
  ids = site_ids(body, sites)
  targets = jnp.asarray(targets, jnp.float32)
  if targets.ndim != 3 or targets.shape[1:] != (len(ids), 3):
    raise ConfigError(f"ik targets: shape {targets.shape}, expected (K, {len(ids)}, 3) for "
                      f"sites {list(sites)}")
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  rest = jnp.asarray(0.5 * (lo + hi) if theta_rest is None else theta_rest, jnp.float32)
  init = rest if theta_init is None else jnp.asarray(theta_init, jnp.float32)
  w = jnp.ones(len(ids)) if weights is None else jnp.asarray(weights, jnp.float32)
  n_iter = np.full(targets.shape[0], int(iterations), np.int32)
  if first_iterations is not None:
    n_iter[0] = int(first_iterations)
  return _solve_path(body, targets, jnp.asarray(n_iter), init, rest, w, jnp.float32(damping),
                     jnp.float32(rest_gain), sites=ids)


def check_reachable(result: IKResult, tolerance: Sequence[float], *, field: str,
                    sites: Sequence[str], times: np.ndarray | None = None) -> None:
  """Raise when any site misses its target by more than its tolerance.

  Args:
    result: the solve.
    tolerance: ``(S,)`` largest acceptable miss per site, m.
    field: the config field the path came from (named in the message).
    sites: the site names (for the message).
    times: ``(K,)`` times of the targets, s (for the message).

  Raises:
    ConfigError: naming ``field``, how many targets are unreachable, the worst one, its
      time and target, and the hint to move the path or the object.
  """
  err = np.asarray(result.error)
  tol = np.asarray(tolerance, np.float64)[None]
  bad = err > tol
  if not bad.any():
    return
  k, s = np.unravel_index(np.argmax(np.where(bad, err - tol, -np.inf)), err.shape)
  when = f" at t = {times[k]:.2f} s" if times is not None else f" (target {k})"
  target = np.asarray(result.target)[k, s]
  reached = np.asarray(result.position)[k, s]
  raise ConfigError(
      f"{field}: {int(bad.any(-1).sum())} of {err.shape[0]} targets are out of reach; worst: "
      f"site {sites[s]!r} misses by {1e3 * err[k, s]:.1f} mm (tolerance "
      f"{1e3 * tol[0, s]:.1f} mm){when}: target {np.round(target, 3).tolist()}, reached "
      f"{np.round(reached, 3).tolist()}. "
      f"Move the path or the object closer, or raise the tolerance.")
