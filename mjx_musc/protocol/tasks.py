"""Task experiments: box wiping (paper §IV-C) and drawing (§IV-D).

The robot plans a tool path on the object's *nominal* pose: Cartesian waypoints in the
object's frame → keyframes → IK (:func:`mjx_musc.protocol.ik.solve_ik`) → ``θ_ref`` → CTRL of its
body model (:func:`mjx_musc.protocol.teaching.plan_original`). Each of ``V`` random variations
moves the object (position, yaw), draws the teacher's guidance stiffness and pressing
depth, and the load-cell noise. Per variation, one batch runs

1. the **original**: the plan on the varied scene, no teacher (body-model error and the
   object's pose let the tool leave the surface);
2. the **teaching**: the same commands while the teacher's impedance hand
   (:class:`mjx_musc.sim.human.ImpedanceHand`, at ``body.force_site``) pulls the tool toward
   the modified path — ``press``: the plan pushed ``depth`` beyond the surface (wiping);
   ``circle``: a circle on the surface (drawing); the tension limiter on or off;
3. every method's **reproduction** (:mod:`mjx_musc.protocol.compensation`) without the teacher,
   limiter off; ``masked_methods`` again with ``masked_muscles`` left out of the
   compensation (rows ``<method>-mask``).

All rollouts go through one compiled program with contacts (:data:`TASK_SIGNALS`).
Metrics over the evaluated ``window`` (per variation, then mean and 95 % CI over
variations): contact fraction (keyframes with the tool's normal force above
``contact_threshold``), mean normal force, path error (tool position against the
teaching's, mm), ``E`` (joint error against the teaching, deg); for drawing also the
in-contact trace on the board against the taught trace (mean distance, circularity
error of a fitted circle). A variation whose rollouts hold NaN/inf is left out of every
row, named in ``metrics.json``.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mjx_musc.model import mae
from mjx_musc.protocol import compensation, ik, teaching
from mjx_musc.report import plotting, sanity
from mjx_musc.sim import human, rollouts, simulate
from mjx_musc.sim.body import Body, load_body, mocap_poses, without_contacts
from mjx_musc.runners.comparison import (body_model_for, load_checkpoint, muscle_mask, physics_reports,
                                 ratio_cell)
from mjx_musc.runners.config import TaskRunConfig, parse_config, to_yaml, validate_task
from mjx_musc.runners.demo import Progress, enable_compilation_cache
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.frames import quat_yaw, to_world, yaw_matrix, yaw_quat
from mjx_musc.sim.params import RealismConfig, SimParams, sim_params
from mjx_musc.runs import RunDir, completed_run
from mjx_musc.report.stats import mean_ci, paired_ratio_ci

Array = jax.Array
#: Signals the task's rollout program computes (teaching data, joints, sites, contacts).
TASK_SIGNALS = teaching.TEACHING_SIGNALS + ("site_pos", "contact_force")
#: Rows before the methods' reproductions.
ROLES = ("original", "teaching")


# ------------------------------------------------------------------------- setup


@dataclasses.dataclass(frozen=True)
class TaskSetup:
  """What a task run loads and plans before its run directory exists.

  Attributes:
    body: the simulated scene.
    params: the simulated hardware (the task's limiter setting and ``f_max``).
    nominal: the robot's nominal parameters (realism off).
    spec: static rollout settings.
    mocap: index of the task's object among the scene's mocap bodies.
    object_pos: ``(3,)`` the object's nominal position, m.
    object_yaw: its nominal yaw, rad.
    tool_site: index of the tool in ``body.config.record_sites``.
    contact_geom: index of the touched object's geom in ``body.config.contact_geoms``.
    path_local: ``(T, 3)`` the planned tool path in the object frame, m.
    plan: ``(T, 3)`` the planned tool path in the world (nominal pose), m.
    ik: the IK solution of the plan (``theta`` is ``θ_ref``).
    theta_ref: ``(T, n_joints)`` rad.
    masks: ``[(suffix, mask)]``: ``("", mask of excluded_muscles)`` and, with
      ``masked_methods``, ``("-mask", mask also leaving masked_muscles out)``.
    loaded: the MAE of ``experiment.mae.checkpoint``, if given.
    note: one line describing it.
  """

  body: Body
  params: SimParams
  nominal: SimParams
  spec: simulate.RolloutSpec
  mocap: int
  object_pos: np.ndarray
  object_yaw: float
  tool_site: int
  contact_geom: int
  path_local: np.ndarray
  plan: np.ndarray
  ik: ik.IKResult
  theta_ref: np.ndarray
  masks: list[tuple[str, np.ndarray | None]]
  loaded: mae.MAEModel | None
  note: str


def _object(body: Body, name: str) -> tuple[int, np.ndarray, float, int]:
  """``(mocap index, position, yaw, geom index in contact_geoms)`` of the task's object."""
  m = body.mj_model
  bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
  if bid < 0:
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(m.nbody)]
    raise ConfigError(f"experiment.object: the scene {body.config.mjcf!r} has no body {name!r} "
                      f"(bodies: {names})")
  mocap = int(m.body_mocapid[bid])
  if mocap < 0:
    raise ConfigError(f"experiment.object: body {name!r} of {body.config.mjcf!r} is not a mocap "
                      "body; declare it <body name=... mocap=\"true\"> so each variation can "
                      "place it")
  geoms = [i for i, g in enumerate(body.spec.contact_geom_ids) if int(m.geom_bodyid[g]) == bid]
  if not geoms:
    raise ConfigError(f"body.contact_geoms: list a geom of the task's object {name!r} (the "
                      "tool's normal force on it is the task's contact signal), got "
                      f"{body.config.contact_geoms}")
  return mocap, np.asarray(m.body_pos[bid], np.float64), quat_yaw(m.body_quat[bid]), geoms[0]


def load_task(cfg: TaskRunConfig) -> TaskSetup:
  """Load the scene, plan the tool path by IK and (if given) load the MAE checkpoint.

  Raises:
    ConfigError: a config that does not fit the scene (the object, sites, muscles, the
      force site, an unreachable path, a duration that is not whole keyframes).
  """
  exp = cfg.experiment
  body = load_body(cfg.body)
  controller = cfg.controller
  if exp.f_max is not None:
    controller = dataclasses.replace(
        controller, limiter=dataclasses.replace(controller.limiter, f_max=exp.f_max))
  params = sim_params(body, controller, cfg.realism)
  nominal = sim_params(body, controller, RealismConfig(enabled=False))
  mocap, pos, yaw, geom = _object(body, exp.object)
  tool = exp.ik.sites[0]
  if tool not in cfg.body.record_sites:
    raise ConfigError(f"body.record_sites: list the task's tool site {tool!r} "
                      f"(experiment.ik.sites[0]), got {cfg.body.record_sites}")
  if cfg.body.force_site != tool:
    raise ConfigError(f"body.force_site ({cfg.body.force_site!r}) must be the task's tool "
                      f"site experiment.ik.sites[0] ({tool!r}): the teacher guides the tool")
  period = controller.keyframe_period
  n_kf = int(round(exp.path.duration / period))
  if n_kf < 2 or abs(n_kf * period - exp.path.duration) > 1e-6:
    raise ConfigError(f"experiment.path.duration ({exp.path.duration}) must be a multiple of "
                      f"controller.keyframe_period ({period}) of at least two keyframes")
  base = muscle_mask(body, exp.excluded_muscles)
  masks: list[tuple[str, np.ndarray | None]] = [("", base)]
  if exp.masked_methods:
    try:
      extra = muscle_mask(body, list(exp.excluded_muscles) + list(exp.masked_muscles))
    except ConfigError as e:
      raise ConfigError(str(e).replace("experiment.excluded_muscles",
                                       "experiment.masked_muscles")) from None
    masks.append(("-mask", extra))

  path_local = teaching.interpolate_waypoints(np.asarray(exp.path.waypoints), exp.path.times,
                                              n_keyframes=n_kf, keyframe_period=period)
  plan = to_world(path_local, pos, yaw)
  targets = np.stack([to_world(path_local + np.asarray(o), pos, yaw) for o in exp.ik.offsets],
                     axis=1)
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  rest = None if exp.ik.rest is None else lo + np.asarray(exp.ik.rest) * (hi - lo)
  if exp.ik.rest is not None and len(exp.ik.rest) != len(lo):
    raise ConfigError(f"experiment.ik.rest: {len(lo)} fractions (joints "
                      f"{list(body.spec.joint_names)}), got {len(exp.ik.rest)}")
  # Converge on the first point from the rest posture before following the path.
  first = ik.solve_ik(body, targets[:1], sites=exp.ik.sites, weights=exp.ik.weights,
                      theta_rest=rest, damping=exp.ik.damping, rest_gain=exp.ik.rest_gain,
                      iterations=4 * exp.ik.iterations)
  sol = ik.solve_ik(body, targets, sites=exp.ik.sites, weights=exp.ik.weights,
                    theta_init=first.theta[0], theta_rest=rest, damping=exp.ik.damping,
                    rest_gain=exp.ik.rest_gain, iterations=exp.ik.iterations)
  sol = jax.device_get(sol)
  ik.check_reachable(sol, exp.ik.tolerance, field="experiment.path.waypoints",
                     sites=exp.ik.sites, times=period * (1 + np.arange(n_kf)))
  spec = simulate.rollout_spec(body, n_kf, controller)
  loaded = load_checkpoint(exp, body)
  note = (f"{cfg.body.mjcf}: object {exp.object!r}, tool {tool!r}; {n_kf} keyframes; IK "
          f"miss {1e3 * float(np.max(sol.error[:, 0])):.2f} mm max"
          + (f"; MAE from {exp.mae.checkpoint}" if loaded is not None else ""))
  return TaskSetup(body=body, params=params, nominal=nominal, spec=spec, mocap=mocap,
                   object_pos=pos, object_yaw=yaw,
                   tool_site=list(cfg.body.record_sites).index(tool), contact_geom=geom,
                   path_local=path_local, plan=plan, ik=sol,
                   theta_ref=np.asarray(sol.theta, np.float32), masks=masks, loaded=loaded,
                   note=note)


# -------------------------------------------------------------------- variations


@dataclasses.dataclass(frozen=True)
class Variations:
  """``V`` random variations of a task (NumPy, leading axis ``V``).

  Attributes:
    object_pos: ``(V, 3)`` the object's position, m.
    object_yaw: ``(V,)`` its yaw, rad.
    stiffness: ``(V,)`` the teacher's stiffness, N/m.
    depth: ``(V,)`` how far beyond the surface the teacher pulls, m.
    keys: ``(3, V, 2)`` load-cell noise keys of original, teaching and reproduction.
  """

  object_pos: np.ndarray
  object_yaw: np.ndarray
  stiffness: np.ndarray
  depth: np.ndarray
  keys: np.ndarray


def draw_variations(exp: Any, setup: TaskSetup) -> Variations:
  """The ``n_variations`` draws of ``experiment.seed`` (variation ``i`` is the same for
  every ``n_variations``: keys are split per variation).

  The object's position is uniform in ``position_center ± position`` (world axes) about
  its nominal one: the centre shifts every variation by the same offset, so the same
  uniform draws with a non-zero centre are the default scene moved (e.g. the box farther
  than planned)."""
  n = exp.n_variations
  per = jax.random.split(jax.random.PRNGKey(exp.seed), n)
  u = np.asarray(jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 0), (6,)))(per),
                 np.float64)
  keys = np.asarray(jax.vmap(lambda j: jax.vmap(
      lambda k: jax.random.fold_in(k, 1 + j))(per))(jnp.arange(3)))
  half = np.asarray(exp.variation.position)
  center = np.asarray(exp.variation.position_center, np.float64)
  span = lambda pair, x: pair[0] + x * (pair[1] - pair[0])
  return Variations(
      object_pos=setup.object_pos + center + (2 * u[:, :3] - 1) * half,
      object_yaw=setup.object_yaw + np.deg2rad(exp.variation.yaw_deg) * (2 * u[:, 3] - 1),
      stiffness=span(exp.guide.stiffness, u[:, 4]), depth=span(exp.guide.depth, u[:, 5]),
      keys=keys)


def guide_path(guide: Any, path_local: np.ndarray, times: np.ndarray, depth: float
               ) -> np.ndarray:
  """``(T, 3)`` the teacher's target for the tool at the keyframes, object frame.

  ``press``: the planned path moved ``depth`` along ``normal``; ``circle``: one turn of
  the circle (``center``, ``radius``, ``axes``, from ``start_angle_deg``) during ``hold``,
  ``depth`` beyond the surface; held at its ends before and after.
  """
  normal = np.asarray(guide.normal, np.float64)
  if guide.shape == "press":
    return path_local + depth * normal
  t0, t1 = guide.hold
  s = np.clip((np.asarray(times) - t0) / (t1 - t0), 0.0, 1.0)
  a = np.deg2rad(guide.start_angle_deg) + 2 * np.pi * s
  ax0, ax1 = (np.asarray(v, np.float64) for v in guide.axes)
  return (np.asarray(guide.center) + depth * normal
          + guide.radius * (np.cos(a)[:, None] * ax0 + np.sin(a)[:, None] * ax1))


def teacher(exp: Any, setup: TaskSetup, var: Variations) -> human.ImpedanceHand:
  """The ``V`` teachers' impedance hands (targets in the world, on the varied objects)."""
  times = setup.spec.keyframe_period * (1 + np.arange(setup.spec.n_keyframes))
  targets = np.stack([to_world(guide_path(exp.guide, setup.path_local, times, d), p, y)
                      for d, p, y in zip(var.depth, var.object_pos, var.object_yaw)])
  v = len(var.depth)
  full = lambda x: jnp.full((v,), x, jnp.float32)
  return human.ImpedanceHand(target=jnp.asarray(targets, jnp.float32),
                             stiffness=jnp.asarray(var.stiffness, jnp.float32),
                             damping=full(exp.guide.damping), max_force=full(exp.guide.max_force),
                             start=full(exp.guide.hold[0]), stop=full(exp.guide.hold[1]))


# ----------------------------------------------------------------------- protocol


@dataclasses.dataclass(frozen=True)
class TaskResult:
  """Everything measured in :func:`teach_and_reproduce_task` (host NumPy arrays).

  Rows ``R = 2 + M`` per variation: original, teaching, then each method.

  Attributes:
    names: the ``R`` row names.
    theta: ``(V, R, T, n_joints)`` rad.
    site_pos: ``(V, R, T, n_sites, 3)`` recorded sites, m.
    contact_force: ``(V, R, T, n_geoms)`` normal forces on the recorded geoms, N.
    tension: ``(V, R, T, n)`` true tensions, N.
    external_force: ``(V, T, 3)`` the teacher's force in teaching, N.
    guide: ``(V, T, 3)`` the teacher's targets, m.
    E: ``(V, M)`` reproduction error against the teaching, deg.
    original: the original motion's commands.
    seconds: wall time per stage.
  """

  names: list[str]
  theta: np.ndarray
  site_pos: np.ndarray
  contact_force: np.ndarray
  tension: np.ndarray
  external_force: np.ndarray
  guide: np.ndarray
  E: np.ndarray
  original: teaching.Original
  seconds: dict[str, float]


def _scenarios(original: teaching.Original, commands: np.ndarray, keys: np.ndarray,
               hands: human.ImpedanceHand, pos: np.ndarray, yaw: np.ndarray, mocap: int,
               n_mocap: int, data_mocap: tuple[np.ndarray, np.ndarray]) -> simulate.Scenario:
  """Rows following ``commands`` with the teacher ``hands`` and the object placed."""
  rows = commands.shape[0]
  silent = teaching.silent(jax.vmap(lambda _: human.no_push())(jnp.arange(1)), rows)
  scen = teaching.motion_scenarios(original, commands, jnp.asarray(keys), silent)
  mpos = np.broadcast_to(data_mocap[0], (rows, n_mocap, 3)).copy()
  mquat = np.broadcast_to(data_mocap[1], (rows, n_mocap, 4)).copy()
  mpos[:, mocap], mquat[:, mocap] = pos, yaw_quat(yaw)
  return scen.replace(hand=hands, mocap_pos=jnp.asarray(mpos, jnp.float32),
                      mocap_quat=jnp.asarray(mquat, jnp.float32))


def teach_and_reproduce_task(exp: Any, setup: TaskSetup, model: teaching.BodyModel,
                             var: Variations, *, say: Any = None, backend: str = "mjx"
                             ) -> TaskResult:
  """Original, teaching and every method's reproduction for each variation.

  Args:
    exp: the task's experiment config (methods, masks, limiter, guide, batch size).
    setup: the loaded task (:func:`load_task`).
    model: the robot's body model.
    var: the variations (:func:`draw_variations`).
    say: progress printer.
    backend: the rollouts' engine, ``"mjx"`` or ``"c"`` (:mod:`mjx_musc.sim.rollouts`).
  """
  say = say or (lambda _: None)
  body, spec = setup.body, setup.spec
  seconds: dict[str, float] = {}
  v = len(var.depth)
  methods = compensation.get_methods(exp.methods)
  masked = compensation.get_methods(exp.masked_methods)
  n_mocap = int(body.mj_model.nmocap)
  data_mocap = mocap_poses(body)
  hands = teacher(exp, setup, var)
  none = jax.vmap(lambda _: human.no_hand(spec.n_keyframes))(jnp.arange(v))
  cat = lambda *trees: jax.tree.map(lambda *x: jnp.concatenate(x), *trees)
  chunk = int(max(1, min(exp.batch_size, 2 * v)))  # one chunk size: one compiled program
  progress = lambda what: (lambda done, total: say(f"      {what}: {done}/{total} rollouts"))

  t0 = time.perf_counter()
  original = jax.device_get(teaching.plan_original(body, model, setup.nominal, setup.theta_ref))
  seconds["original"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  l_ref = np.broadcast_to(np.asarray(original.l_ref), (2 * v,) + original.l_ref.shape)
  scen = _scenarios(original, l_ref, np.concatenate([var.keys[0], var.keys[1]]),
                    cat(none, hands), np.concatenate([var.object_pos] * 2),
                    np.concatenate([var.object_yaw] * 2), setup.mocap, n_mocap, data_mocap)
  params = teaching.with_limiter(setup.params, jnp.full((2 * v,), float(exp.limiter)))
  out = rollouts.batch_rollout_chunks(body, params, scen, spec, chunk=chunk, keep=TASK_SIGNALS,
                                      callback=progress("original and teaching"),
                                      backend=backend)
  seconds["teaching"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  teach = {k: x[v:] for k, x in out.items()}
  commands, names, terms = [], [], None
  for suffix, mask in setup.masks:
    group = methods if suffix == "" else masked
    rep = teaching.reproduction_commands(  # the terms once, for every mask
        group, model, setup.nominal, original, jnp.asarray(teach["l"]),
        jnp.asarray(teach["f"]), jnp.asarray(teach["delta_l_e"]), muscle_mask=mask,
        terms=terms)
    terms = rep.terms
    commands.append(np.asarray(jax.device_get(rep.commands)))
    names += [m.name + suffix for m in group]
  cmd = np.concatenate(commands)  # (M, V, T, n)
  n_meth = cmd.shape[0]
  seconds["compensation"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  rows = v * n_meth
  rep_cmd = np.moveaxis(cmd, 0, 1).reshape((rows,) + cmd.shape[2:])  # variation-major
  rep_hands = jax.vmap(lambda _: human.no_hand(spec.n_keyframes))(jnp.arange(rows))
  rep_scen = _scenarios(original, rep_cmd, np.repeat(var.keys[2], n_meth, axis=0), rep_hands,
                        np.repeat(var.object_pos, n_meth, axis=0),
                        np.repeat(var.object_yaw, n_meth, axis=0), setup.mocap, n_mocap,
                        data_mocap)
  rep_params = teaching.with_limiter(setup.params, jnp.zeros(rows))
  rep = rollouts.batch_rollout_chunks(
      body, rep_params, rep_scen, spec, chunk=chunk, keep=TASK_SIGNALS,
      outputs=("theta", "site_pos", "contact_force", "tension", "external_force"),
      callback=progress("reproduction"), backend=backend)
  seconds["reproduction"] = time.perf_counter() - t0

  per = lambda key: np.concatenate([out[key].reshape((2, v) + out[key].shape[1:]).swapaxes(0, 1),
                                    rep[key].reshape((v, n_meth) + rep[key].shape[1:])], axis=1)
  theta = per("theta")
  E = np.asarray(compensation.reproduction_error(theta[:, 1:2], theta[:, 2:]).E)
  return TaskResult(names=list(ROLES) + names, theta=theta, site_pos=per("site_pos"),
                    contact_force=per("contact_force"), tension=per("tension"),
                    external_force=out["external_force"][v:], guide=np.asarray(hands.target),
                    E=E, original=original, seconds=seconds)


# ------------------------------------------------------------------------ metrics


def window_keyframes(n_keyframes: int, period: float, window: Sequence[float]) -> np.ndarray:
  """``(T,)`` keyframes whose time ``(k + 1) · period`` lies in ``[start, end]``."""
  t = period * (1 + np.arange(n_keyframes))
  return (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)


def board_coordinates(points: np.ndarray, pos: np.ndarray, yaw: float,
                      axes: Sequence[Sequence[float]]) -> np.ndarray:
  """``(..., 2)`` coordinates of world points in the plane of ``axes`` (object frame)."""
  local = np.einsum("ji,...j->...i", yaw_matrix(np.asarray(yaw)), np.asarray(points) - pos)
  return local @ np.asarray(axes, np.float64).T


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
  """``(P,)`` distance of each point ``(P, D)`` to the polyline ``(Q, D)`` (``Q >= 1``)."""
  if len(line) == 1:
    return np.linalg.norm(points - line[0], axis=-1)
  a, b = line[:-1], line[1:]
  ab = b - a
  s = np.clip(np.einsum("pqd,qd->pq", points[:, None] - a[None], ab)
              / np.maximum(np.sum(ab * ab, -1), 1e-18), 0.0, 1.0)
  closest = a[None] + s[..., None] * ab[None]
  return np.linalg.norm(points[:, None] - closest, axis=-1).min(axis=1)


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float, float]:
  """Least-squares circle through ``(P, 2)`` points (Kåsa: ``u² + v² + D u + E v + F = 0``).

  Returns:
    ``(center, radius, circularity_error)`` with the error the RMS of
    ``|p − center| − radius`` over ``radius`` (0 for points on a circle; 0.11 for points
    spread evenly over a square's perimeter).
  """
  A = np.c_[points, np.ones(len(points))]
  sol = np.linalg.lstsq(A, -np.sum(points ** 2, -1), rcond=None)[0]
  center = -0.5 * sol[:2]
  radius = float(np.sqrt(max(center @ center - sol[2], 0.0)))
  r = np.linalg.norm(points - center, axis=-1)
  return center, radius, float(np.sqrt(np.mean((r - radius) ** 2)) / max(radius, 1e-12))


def task_metrics(exp: Any, setup: TaskSetup, var: Variations, res: TaskResult
                 ) -> dict[str, np.ndarray]:
  """Per variation and row: ``{metric: (V, R)}`` (NaN where undefined, e.g. no contact).

  Metrics: ``contact_fraction``, ``mean_normal_force_n`` (over the window, zero where
  off), ``path_error_mm`` (tool against the teaching's tool, time-aligned),
  ``E_deg`` (NaN for original and teaching: they are the reference); drawing also
  ``trace_distance_mm`` (each in-contact point's distance to the teaching's in-contact
  trace, in the board plane), ``circularity_error`` and ``circle_radius_mm`` (a circle
  fitted to the in-contact trace; at least 5 points).
  """
  win = window_keyframes(setup.spec.n_keyframes, setup.spec.keyframe_period, exp.window)
  force = res.contact_force[..., setup.contact_geom][..., win]  # (V, R, W)
  tool = res.site_pos[:, :, :, setup.tool_site][:, :, win]  # (V, R, W, 3)
  touch = force > exp.contact_threshold
  v, r = force.shape[:2]
  out = {"contact_fraction": touch.mean(-1), "mean_normal_force_n": force.mean(-1),
         "path_error_mm": 1e3 * np.linalg.norm(tool - tool[:, 1:2], axis=-1).mean(-1),
         "E_deg": np.concatenate([np.full((v, 2), np.nan), res.E], axis=1)}
  if exp.kind == "drawing":
    dist, circ, radius = (np.full((v, r), np.nan) for _ in range(3))
    for i in range(v):
      uv = board_coordinates(tool[i], var.object_pos[i], var.object_yaw[i], exp.guide.axes)
      taught = uv[1][touch[i, 1]]
      for j in range(r):
        pts = uv[j][touch[i, j]]
        if len(taught) >= 1 and len(pts) >= 1:
          dist[i, j] = 1e3 * polyline_distance(pts, taught).mean()
        if len(pts) >= 5:
          _, rad, err = fit_circle(pts)
          circ[i, j], radius[i, j] = err, 1e3 * rad
    out |= {"trace_distance_mm": dist, "circularity_error": circ, "circle_radius_mm": radius}
  return out


def nonfinite_variations(res: TaskResult) -> tuple[np.ndarray, list[dict[str, Any]]]:
  """``(V,)`` flags of variations with NaN/inf in any row, and one record per such one."""
  fin = lambda x: np.isfinite(x.reshape(x.shape[:2] + (-1,))).all(-1)  # (V, R)
  ok = fin(res.theta) & fin(res.site_pos) & fin(res.contact_force) & fin(res.tension)
  bad = ~ok.all(-1)
  where = [{"variation": int(i), "rows": [res.names[j] for j in np.nonzero(~ok[i])[0]]}
           for i in np.nonzero(bad)[0]]
  return bad, where


#: Metrics whose ratio to NONE's / THETA's is a comparison of sizes (task_table's ratios;
#: a fitted circle's radius is not: its target is the guide's).
RATIO_METRICS = ("contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg",
                 "trace_distance_mm", "circularity_error")
#: The references of the ratios.
RATIO_REFERENCES = ("NONE", "THETA")


def task_table(metrics: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
               *, n_resamples: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
  """Long table: one row per (row name, metric).

  Args:
    metrics: ``{metric: (V, R)}`` (:func:`task_metrics`).
    names: the ``R`` row names.
    valid: ``(V,)`` variations kept.
    n_resamples, seed: of the ratios' paired bootstrap
      (:func:`mjx_musc.report.stats.paired_ratio_ci`).

  Returns:
    Rows ``row, metric, n`` (defined values over the valid variations), ``n_valid``,
    ``mean, std, ci95_low, ci95_high`` (Student t), ``median`` and, for each reference
    of :data:`RATIO_REFERENCES` among the rows, ``ratio_to_<REF>, ratio_<ref>_lo,
    ratio_<ref>_hi``: the ratio of the means over the variations where both rows are
    defined and its paired bootstrap 95 % interval (NaN for metrics not in
    :data:`RATIO_METRICS`).
  """
  refs = [r for r in RATIO_REFERENCES if r in names]
  nan = float("nan")
  rows = []
  for j, name in enumerate(names):
    for key, x in metrics.items():
      vals = x[valid, j]
      vals = vals[np.isfinite(vals)]
      if not vals.size:
        if key == "E_deg" and name in ROLES:
          continue
        m = sd = lo = hi = med = nan
      else:
        m, sd, lo, hi = mean_ci(vals)
        med = float(np.median(vals))
      row = {"row": name, "metric": key, "n": int(vals.size), "n_valid": int(valid.sum()),
             "mean": m, "std": sd, "ci95_low": lo, "ci95_high": hi, "median": med}
      for ref in refs:
        k = list(names).index(ref)
        both = valid & np.isfinite(x[:, j]) & np.isfinite(x[:, k])  # paired variations
        a, b = x[both, j], x[both, k]
        ratio = rlo = rhi = nan
        if key in RATIO_METRICS and a.size and b.mean() > 0:
          ratio = float(a.mean() / b.mean())
          rlo, rhi = paired_ratio_ci(a, b, n_resamples=n_resamples, seed=seed)
        row |= {f"ratio_to_{ref}": ratio, f"ratio_{ref.lower()}_lo": rlo,
                f"ratio_{ref.lower()}_hi": rhi}
      rows.append(row)
  return rows


def paired_table(metrics: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
                 *, reference: str = "ALL") -> list[dict[str, Any]]:
  """Paired differences ``row − reference`` per metric over the variations where both
  are defined (the same scene, teacher and noise)."""
  if reference not in names:
    return []
  ref = list(names).index(reference)
  rows = []
  for j, name in enumerate(names):
    if j == ref:
      continue
    for key, x in metrics.items():
      d = x[valid, j] - x[valid, ref]
      d = d[np.isfinite(d)]
      if not d.size:
        continue
      m, _, lo, hi = mean_ci(d)
      rows.append({"row": name, "reference": reference, "metric": key, "n": int(d.size),
                   "mean_diff": m, "ci95_low": lo, "ci95_high": hi})
  return rows


def format_task_table(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], *,
                      markdown: bool = False, stat: str = "mean") -> str:
  """Rows × metrics as terminal text or Markdown: ``stat`` ``"mean"`` gives
  ``mean [95 % CI]``, ``"median"`` the median, ``"NONE"`` / ``"THETA"`` the ratio to that
  row with its paired bootstrap CI (``0.70 [0.62, 0.80]``)."""
  by = {(r["row"], r["metric"]): r for r in rows}
  names = list(dict.fromkeys(r["row"] for r in rows))

  def cell(name: str, key: str) -> str:
    r = by.get((name, key))
    if r is None or not np.isfinite(r["mean"]):
      return "—" if r is None else f"n/a (n={r['n']})"
    short = f" (n={r['n']})" if r["n"] < r["n_valid"] else ""
    if stat == "median":
      return f"{r['median']:.3g}{short}"
    if stat in RATIO_REFERENCES:
      return ratio_cell(r, stat) if np.isfinite(r.get(f"ratio_to_{stat}", np.nan)) else "—"
    ci = (f" [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]" if np.isfinite(r["ci95_low"])
          else "")
    return f"{r['mean']:.3g}{ci}{short}"

  head = ["row"] + list(metrics)
  body = [[n] + [cell(n, k) for k in metrics] for n in names]
  if markdown:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in body]) + "\n"
  widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
  fmt = lambda c: "  ".join(x.ljust(w) for x, w in zip(c, widths))
  return "\n".join([fmt(head)] + [fmt(c) for c in body]) + "\n"


def task_table_markdown(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> str:
  """``task_table.md``: mean [95 % CI], median, and the ratios to NONE and THETA (paired
  over variations, bootstrap 95 % CI) of the metrics where a ratio makes sense."""
  names = {r["row"] for r in rows}
  ratios = [k for k in metrics if k in RATIO_METRICS]
  parts = [("mean [95 % CI] over variations", "mean", list(metrics)),
           ("median over variations", "median", list(metrics))]
  parts += [(f"ratio to {ref}'s mean (paired variations) [95 % bootstrap CI]", ref, ratios)
            for ref in RATIO_REFERENCES if ref in names]
  return "\n".join(f"{title}:\n\n{format_task_table(rows, keys, markdown=True, stat=stat)}"
                   for title, stat, keys in parts)


# ------------------------------------------------------------------------ figures


def _times(setup: TaskSetup) -> np.ndarray:
  return setup.spec.keyframe_period * (1 + np.arange(setup.spec.n_keyframes))


def _shown(names: Sequence[str]) -> list[str]:
  return [n for n in ("ALL", "ALL-mask", "NONE", "THETA") if n in names]


def wiping_figure(exp: Any, setup: TaskSetup, var: Variations, res: TaskResult,
                  i: int) -> Figure:
  """Side view of the hand paths of variation ``i`` over the box, and the normal force."""
  fig = Figure(figsize=(11, 4.4), layout="constrained")
  ax, axf = fig.subplots(1, 2, width_ratios=[1, 1.3])
  g = setup.body.mj_model.geom_size[setup.body.spec.contact_geom_ids[setup.contact_geom]]
  c = var.object_pos[i]
  ax.add_patch(Rectangle((c[0] - g[0], c[2] - g[2]), 2 * g[0], 2 * g[2], color="0.85",
                         label="box (this variation)"))
  tool = res.site_pos[i, :, :, setup.tool_site]
  ax.plot(setup.plan[:, 0], setup.plan[:, 2], "k:", lw=1, label="IK plan (nominal box)")
  rows = ["original", "teaching"] + _shown(res.names)
  colors = plotting._colors(len(rows))
  for k, name in enumerate(rows):
    j = res.names.index(name)
    ax.plot(tool[j, :, 0], tool[j, :, 2], color="k" if name == "teaching" else colors[k],
            lw=2.0 if name == "teaching" else 1.2, label=name)
    axf.plot(_times(setup), res.contact_force[i, j, :, setup.contact_geom],
             color="k" if name == "teaching" else colors[k],
             lw=2.0 if name == "teaching" else 1.2, label=name)
  ax.set_aspect("equal")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("z (m)")
  ax.set_title(f"hand centre, variation {i}", fontsize="medium")
  ax.legend(fontsize="x-small")
  axf.axvspan(*exp.window, color="0.9", lw=0, label="vertical stroke")
  axf.set_xlabel("time (s)")
  axf.set_ylabel("normal force on the box (N)")
  axf.grid(alpha=0.3)
  axf.legend(fontsize="x-small", ncol=2)
  fig.suptitle("box wiping: original, teaching and reproductions")
  return fig


def drawing_figure(exp: Any, setup: TaskSetup, var: Variations, res: TaskResult,
                   i: int) -> Figure:
  """The paper's drawing result: the pen-tip traces on the board while in contact —
  original (square), teaching (circle), reproductions — for variation ``i``."""
  rows = ["original", "teaching"] + _shown(res.names)
  fig = Figure(figsize=(3.0 * len(rows), 3.4), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(rows), sharex=True, sharey=True))
  win = window_keyframes(setup.spec.n_keyframes, setup.spec.keyframe_period, exp.window)
  uv = lambda p: 1e3 * board_coordinates(p, var.object_pos[i], var.object_yaw[i],
                                         exp.guide.axes)
  plan = uv(to_world(setup.path_local, var.object_pos[i], var.object_yaw[i]))[win]
  circle = uv(res.guide[i])[win]
  for ax, name in zip(axes, rows):
    j = res.names.index(name)
    p = uv(res.site_pos[i, j, :, setup.tool_site])[win]
    touch = res.contact_force[i, j, win, setup.contact_geom] > exp.contact_threshold
    ax.plot(plan[:, 0], plan[:, 1], ":", color="0.6", lw=1)
    ax.plot(circle[:, 0], circle[:, 1], "--", color="0.6", lw=1)
    ax.plot(p[:, 0], p[:, 1], color="0.8", lw=0.8)
    ax.plot(np.where(touch, p[:, 0], np.nan), np.where(touch, p[:, 1], np.nan), "C0", lw=2)
    ax.set_title(f"{name} ({100 * touch.mean():.0f} % contact)", fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("board y (mm)")
  axes[0].set_ylabel("board z (mm)")
  fig.suptitle(f"drawing, variation {i}: pen tip in contact (blue), off the board (grey); "
               "planned square dotted, guided circle dashed", fontsize="medium")
  return fig


def bars_figure(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], title: str
                ) -> Figure:
  """Mean of each metric per row with 95 % CIs."""
  fig = Figure(figsize=(3.6 * len(metrics), 3.6), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(metrics)))
  names = list(dict.fromkeys(r["row"] for r in rows))
  colors = plotting._colors(len(names))
  for ax, key in zip(axes, metrics):
    block = {r["row"]: r for r in rows if r["metric"] == key}
    shown = [n for n in names if n in block]
    mean = np.array([block[n]["mean"] for n in shown])
    err = np.array([[m - block[n]["ci95_low"], block[n]["ci95_high"] - m]
                    for n, m in zip(shown, mean)]).T
    ax.bar(np.arange(len(shown)), mean, yerr=np.nan_to_num(err), capsize=3,
           color=[colors[names.index(n)] for n in shown])
    ax.set_xticks(np.arange(len(shown)), shown, rotation=60, ha="right", fontsize="small")
    ax.set_title(key, fontsize="medium")
    ax.grid(alpha=0.3, axis="y")
  fig.suptitle(title)
  return fig


# ------------------------------------------------------------------------- the run


def _metric_order(kind: str) -> list[str]:
  base = ["contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg"]
  if kind == "drawing":
    return ["trace_distance_mm", "circularity_error", "contact_fraction", "path_error_mm",
            "E_deg", "circle_radius_mm", "mean_normal_force_n"]
  return base


def run_task(cfg: TaskRunConfig | Mapping[str, Any] | Any, *,
             overrides: Sequence[str] | None = None, verbose: bool = True) -> pathlib.Path:
  """Run a task experiment (module docstring) and write a complete run directory.

  Outputs: ``config.yaml``, ``task_table.csv``/``.md`` (row × metric, mean and 95 % CI
  over variations, median, ratios to NONE and THETA with paired bootstrap 95 % CIs:
  :func:`task_table`), ``task_paired.csv`` (each row − ALL over the same variations),
  ``task_per_variation.csv``, ``task.npz`` (no pickle), the task's figure
  (``wiping.png`` / ``drawing.png``), ``task_bars.png``, the rendered sequence
  (``video/``, or a message in ``metrics.json`` where no OpenGL backend exists),
  ``metrics.json``, ``COMPLETE`` last.

  Raises:
    ConfigError: bad config (before any directory is made).
    NonFiniteRolloutError: every variation non-finite (the run is marked ``FAILED``).
  """
  from mjx_musc.report import render

  t_start = time.perf_counter()
  cfg = validate_task(cfg) if isinstance(cfg, TaskRunConfig) else parse_config(cfg)
  if not isinstance(cfg, TaskRunConfig):
    raise TypeError(f"run_task needs experiment.kind=wiping or drawing, got "
                    f"{cfg.experiment.kind!r}")
  exp = cfg.experiment
  if done := completed_run(cfg.run.dir, to_yaml(cfg), resume=cfg.run.resume, verbose=verbose):
    return done
  if cfg.run.jax_cache_dir:
    enable_compilation_cache(cfg.run.jax_cache_dir)
  train = exp.body_model == "mae" and exp.mae.checkpoint is None
  backend = rollouts.resolve_backend(cfg.backend)
  progress = Progress(5 + (3 if train else 0), verbose)
  n_meth = len(exp.methods) + len(exp.masked_methods)
  progress.say(f"mjx-musc {exp.name} ({exp.kind}): {exp.n_variations} variations × "
               f"{n_meth} reproductions, limiter {'on' if exp.limiter else 'off'} in teaching, "
               f"body model {exp.body_model}, on {jax.default_backend()} "
               f"({jax.devices()[0].device_kind}), {backend} rollouts")
  with progress.stage("load", "loading the scene and planning the path by IK") as st:
    setup = load_task(cfg)
    st.note = setup.note

  run = RunDir.create(cfg.run.dir, root=cfg.run.root, experiment=exp.name,
                      resume=cfg.run.resume)
  progress.say(f"      run directory: {run.path}")
  metrics: dict[str, Any] = {"experiment": exp.name, "kind": exp.kind,
                             "backend": jax.default_backend(),
                             "device": jax.devices()[0].device_kind,
                             "rollout_backend": backend,
                             "ik_max_miss_mm": 1e3 * float(np.max(setup.ik.error[:, 0]))}
  with run:
    run.write_metadata(to_yaml(cfg), exp.seed, overrides)
    # The body model never sees the scene's objects (its data would hit them).
    free = dataclasses.replace(setup, body=without_contacts(setup.body))
    model = body_model_for(run, cfg, free, progress, metrics)

    n_roll = exp.n_variations * (2 + n_meth)
    with progress.stage("teach", f"original, teaching and reproductions ({n_roll} rollouts "
                        f"of {exp.path.duration:g} s with contacts)") as st:
      var = draw_variations(exp, setup)
      res = teach_and_reproduce_task(exp, setup, model, var, say=progress.say, backend=backend)
      steps = n_roll * setup.spec.physics_steps
      run_s = res.seconds["teaching"] + res.seconds["reproduction"]
      metrics["rollouts"] = {"seconds": res.seconds, "rollouts": n_roll, "physics_steps": steps,
                             "physics_steps_per_s": steps / max(run_s, 1e-9)}
      st.note = ", ".join(f"{k} {v:.1f} s" for k, v in res.seconds.items())
      sanity.record_sanity(
          physics_reports(setup.body, original_tension=res.tension[:, 0],
                          original_theta=res.theta[:, 0], theta_ref=res.original.theta_ref,
                          teaching_tension=res.tension[:, 1]),
          metrics=metrics, say=progress.say, mjcf=cfg.body.mjcf,
          save=lambda m: run.write_json("metrics.json", m),
          fail=cfg.run.physics_check == "fail")

    with progress.stage("table", "task metrics, tables, arrays") as st:
      bad, excluded = nonfinite_variations(res)
      if excluded:
        progress.say(f"      WARNING: {len(excluded)} variation(s) with NaN/inf left out of "
                     f"every row: {excluded[:10]}")
      if bad.all():
        raise NonFiniteRolloutError(np.nonzero(bad)[0], ["theta"], f"every variation of {exp.name}")
      valid = ~bad
      values = task_metrics(exp, setup, var, res)
      rows = task_table(values, res.names, valid)
      paired = paired_table(values, res.names, valid)
      run.write_csv("task_table.csv", rows)
      order = _metric_order(exp.kind)
      run.write_text("task_table.md", task_table_markdown(rows, order))
      if paired:
        run.write_csv("task_paired.csv", paired)
      run.write_csv("task_per_variation.csv",
                    _per_variation(values, res.names, var, valid, setup.object_pos))
      run.save_npz("task.npz", _arrays(setup, var, res, valid))
      metrics["table"] = rows
      metrics["paired_vs_ALL"] = paired
      metrics["excluded_variations"] = excluded
      metrics["summary"] = _summary(exp, rows, paired, values, res.names, valid)
      st.note = "task_table.csv, task_table.md, task_paired.csv, task_per_variation.csv, task.npz"

    with progress.stage("plot", "figures") as st:
      i = exp.plot_variation
      figure = wiping_figure if exp.kind == "wiping" else drawing_figure
      plotting.save_figure(figure(exp, setup, var, res, i), run.file(f"{exp.kind}.png"))
      plotting.save_figure(bars_figure(rows, order[:4], f"{exp.kind}: mean and 95 % CI over "
                                       f"{int(valid.sum())} variations"),
                           run.file("task_bars.png"))
      st.note = f"{exp.kind}.png, task_bars.png"

    with progress.stage("video", "rendering original, teaching and reproductions") as st:
      metrics["video"] = render.task_video(run.file("video"), exp, setup, var, res)
      st.note = metrics["video"]["message"]

    metrics["stage_s"] = dict(progress.seconds)
    metrics["total_s"] = time.perf_counter() - t_start
    run.write_json("metrics.json", metrics)

  if verbose:
    print()
    print(f"{exp.kind}: mean [95 % CI] over {int(valid.sum())} variations (window "
          f"{exp.window[0]:g}–{exp.window[1]:g} s):")
    print(format_task_table(rows, order), end="")
    for line in metrics["summary"]["lines"]:
      print(line)
    print(f"done in {metrics['total_s']:.1f} s: {run.path}")
  return run.path


def _per_variation(values: Mapping[str, np.ndarray], names: Sequence[str], var: Variations,
                   valid: np.ndarray, nominal_pos: np.ndarray) -> list[dict[str, Any]]:
  rows = []
  for i in range(len(valid)):
    offset = 1e3 * (var.object_pos[i] - nominal_pos)  # from where the robot planned, mm
    for j, name in enumerate(names):
      row = {"variation": i, "row": name, "finite": bool(valid[i]),
             **{f"object_d{a}_mm": float(offset[k]) for k, a in enumerate("xyz")},
             "object_yaw_deg": float(np.rad2deg(var.object_yaw[i])),
             "guide_stiffness": float(var.stiffness[i]), "guide_depth_mm": 1e3 * float(var.depth[i])}
      row.update({k: float(x[i, j]) for k, x in values.items()})
      rows.append(row)
  return rows


def _arrays(setup: TaskSetup, var: Variations, res: TaskResult, valid: np.ndarray
            ) -> dict[str, np.ndarray]:
  return {"names": np.asarray(res.names), "valid": valid, "theta_ref": setup.theta_ref,
          "plan": setup.plan, "path_local": setup.path_local, "theta": res.theta,
          "site_pos": res.site_pos, "contact_force": res.contact_force,
          "external_force": res.external_force, "guide": res.guide, "E": res.E,
          "object_pos": var.object_pos, "object_yaw": var.object_yaw,
          "guide_stiffness": var.stiffness, "guide_depth": var.depth,
          "l_ref": np.asarray(res.original.l_ref), "f_ref": np.asarray(res.original.f_ref),
          "joint_names": np.asarray(setup.body.spec.joint_names),
          "muscle_names": np.asarray(setup.body.spec.muscle_names)}


def _summary(exp: Any, rows: Sequence[Mapping[str, Any]], paired: Sequence[Mapping[str, Any]],
             values: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray
             ) -> dict[str, Any]:
  """The task's headline numbers (what the paper's figure shows) as lines and values.

  Wiping also splits the variations by the paper's situation — the original leaving the
  face (contact on less than half of the stroke) — and gives each row's mean contact
  fraction, normal force and path error in both groups (``split``), and the paper's
  failure case with intervals (:func:`_wiping_misses`).
  """
  get = lambda row, key: next((r for r in rows if r["row"] == row and r["metric"] == key), None)
  fmt = lambda r, unit="": (f"{r['mean']:.3g}{unit} [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]"
                            if r is not None else "—")
  lines, out = [], {}
  if exp.kind == "wiping":
    for name in ("original", "teaching", "ALL", "NONE", "THETA"):
      r = get(name, "contact_fraction")
      if r is not None:
        out[f"{name}_contact_fraction"] = r["mean"]
        lines.append(f"vertical-face contact, {name}: {fmt(r)}")
    c = values["contact_fraction"]
    off = valid & (c[:, names.index("original")] < 0.5)
    groups = {"original_off_face": off, "original_on_face": valid & ~off}
    out["split"] = {
        g: {"n": int(m.sum()), **{name: {k: float(np.mean(values[k][m, j])) if m.any()
                                          else float("nan")
                                          for k in ("contact_fraction", "mean_normal_force_n",
                                                    "path_error_mm")}
                                  for j, name in enumerate(names)}}
        for g, m in groups.items()}
    for g, label in (("original_off_face", "original off the face (< 50 % contact)"),
                     ("original_on_face", "original on the face")):
      block = out["split"][g]
      shown = ", ".join(f"{name} {block[name]['contact_fraction']:.2f}"
                        for name in ("original", "teaching", "ALL", "NONE", "THETA")
                        if name in block)
      lines.append(f"{label}, {block['n']} variations: contact {shown}")
    misses, more = _wiping_misses(values, names, valid, off)
    out |= misses
    lines += more
  else:
    for name in ("ALL", "ALL-mask", "NONE", "THETA", "original"):
      r = get(name, "trace_distance_mm")
      if r is not None:
        out[f"{name}_trace_distance_mm"] = r["mean"]
        lines.append(f"trace distance to the taught circle, {name}: {fmt(r, ' mm')} "
                     f"(n={r['n']})")
    for p in paired:
      if p["metric"] == "trace_distance_mm" and p["row"] in ("NONE", "THETA", "ALL-mask"):
        lines.append(f"  {p['row']} − ALL: {p['mean_diff']:.3g} mm [{p['ci95_low']:.3g}, "
                     f"{p['ci95_high']:.3g}] (paired, n={p['n']})")
  return {"lines": lines, **out}


#: The rows of the wiping failure case's table and its paired differences ``a − b``.
MISS_ROWS = ("original", "teaching", "ALL", "NONE", "THETA")
MISS_PAIRS = (("ALL", "NONE"), ("ALL", "THETA"), ("THETA", "NONE"))
MISS_METRICS = ("contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg")


def _wiping_misses(values: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
                   miss: np.ndarray) -> tuple[dict[str, Any], list[str]]:
  """The paper's failure case: the variations where the original misses the face.

  Args:
    values: ``{metric: (V, R)}`` (:func:`task_metrics`).
    names: the ``R`` row names.
    valid: ``(V,)`` finite variations.
    miss: ``(V,)`` valid variations whose original touched less than half the stroke.

  Returns:
    ``({n_variations, n_valid, original_misses_share, original_misses, original_touches},
    lines)``: ``original_misses`` holds each row's (all rows) mean and Student-t 95 % CI
    (:func:`task_table` over those variations) of :data:`MISS_METRICS` under ``rows`` and
    the paired differences :data:`MISS_PAIRS` (:func:`paired_table`) under ``paired``;
    ``original_touches`` the original's path error where it keeps contact (the rest);
    ``original_misses.teaching_touches`` counts the misses where the teaching has contact
    (>= 0.5: the teacher reached the face).
  """
  keys = [k for k in MISS_METRICS if k in values]
  sub = {k: values[k] for k in keys}
  n_valid = int(valid.sum())
  touch = valid & ~miss
  cell = lambda r: {k: r[k] for k in ("n", "mean", "ci95_low", "ci95_high")}
  table = {(r["row"], r["metric"]): r for r in task_table(sub, names, miss)}
  rows = {name: {k: cell(table[(name, k)]) for k in keys if (name, k) in table}
          for name in names}
  diffs = {(p["row"], p["reference"], p["metric"]): p
           for ref in dict.fromkeys(b for _, b in MISS_PAIRS)
           for p in paired_table(sub, names, miss, reference=ref)}
  paired = [diffs[(a, b, k)] for a, b in MISS_PAIRS for k in keys if (a, b, k) in diffs]
  # The failure case is taught only where the teacher got the hand onto the face.
  teaching_touches = int((miss & (values["contact_fraction"][:, list(names).index("teaching")]
                                  >= 0.5)).sum())
  j = list(names).index("original")
  on = next(r for r in task_table({"path_error_mm": values["path_error_mm"][:, j:j + 1]},
                                  ["original"], touch))
  out = {"n_variations": int(len(valid)), "n_valid": n_valid,
         "original_misses_share": float(miss.sum() / max(n_valid, 1)),
         "original_misses": {"n": int(miss.sum()), "teaching_touches": teaching_touches,
                             "rows": rows, "paired": paired},
         "original_touches": {"n": int(touch.sum()), "path_error_mm": cell(on)}}
  ci = lambda r, of: (f"{r['mean']:.3g} [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]"
                      + (f" (n={r['n']})" if r["n"] < of else ""))
  lines = [f"original misses the face (contact < 0.5) in {int(miss.sum())} of {n_valid} "
           f"variations (share {out['original_misses_share']:.2f}; the teaching touches in "
           f"{teaching_touches} of them); where the original touches ({int(touch.sum())}): "
           f"path error {ci(on, touch.sum()) if touch.any() else '—'} mm"]
  if miss.any():
    for k in keys:
      lines.append(f"  where the original misses, {k}: " + ", ".join(
          f"{name} {ci(rows[name][k], miss.sum())}" for name in MISS_ROWS
          if k in rows.get(name, {}) and np.isfinite(rows[name][k]["mean"])))
    for a, b in MISS_PAIRS:
      got = [p for p in paired if p["row"] == a and p["reference"] == b]
      if got:
        lines.append(f"  {a} − {b} (paired, n={got[0]['n']}): " + ", ".join(
            f"{p['metric']} {p['mean_diff']:+.3g} [{p['ci95_low']:.3g}, {p['ci95_high']:.3g}]"
            for p in got))
  return out, lines
