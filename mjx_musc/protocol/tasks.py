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
import time
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_musc.model import mae
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, ik, teaching
from mjx_musc.sim import human, rollouts, simulate
from mjx_musc.sim.body import Body, load_body, mocap_poses
from mjx_musc.protocol.setup import load_checkpoint, muscle_mask
from mjx_musc.errors import ConfigError
from mjx_musc.frames import quat_yaw, to_world, yaw_matrix, yaw_quat
from mjx_musc.sim.params import RealismConfig, SimParams, sim_params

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


def load_task(cfg: Any) -> TaskSetup:
  """Load the scene, plan the tool path by IK and (if given) load the MAE checkpoint.

  Args:
    cfg: a task run config (:class:`mjx_musc.runners.tasks.TaskRunConfig`): its ``body``,
      ``controller``, ``realism`` and ``experiment`` groups are read.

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


def teach_and_reproduce_task(exp: Any, setup: TaskSetup, model: BodyModel,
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


# ------------------------------------------------------------------------ figures


# ------------------------------------------------------------------------- the run


