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

The scene's config groups (:class:`TaskPathConfig`, :class:`IKConfig`,
:class:`GuideConfig`, :class:`VariationConfig`) and their range checks (``check_*``) are
here, beside the code that reads them; the experiment's schema that holds them is
:class:`mjx_musc.runners.tasks.TaskExperimentConfig`, which these functions read through
the :class:`TaskExperiment` protocol.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any, Literal, Protocol

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_musc.errors import ConfigError
from mjx_musc.frames import quat_yaw, to_world, yaw_matrix, yaw_quat
from mjx_musc.model import mae
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, ik, teaching
from mjx_musc.protocol.setup import MAECheckpoint, load_checkpoint, muscle_mask
from mjx_musc.schema import check_nonneg, check_pair, check_positive, check_vector
from mjx_musc.sim import human, rollouts, simulate
from mjx_musc.sim.body import Body, BodyConfig, load_body, mocap_poses
from mjx_musc.sim.params import ControllerConfig, RealismConfig, SimParams, sim_params

Array = jax.Array
#: Signals the task's rollout program computes (teaching data, joints, sites, contacts).
TASK_SIGNALS = teaching.TEACHING_SIGNALS + ("site_pos", "contact_force")
#: Rows before the methods' reproductions.
ROLES = ("original", "teaching")


# ------------------------------------------------------------------------ config


@dataclasses.dataclass
class TaskPathConfig:
  """The task's tool-site path, planned on the object's nominal pose.

  Attributes:
    duration: length of the motion, s (a multiple of ``controller.keyframe_period``).
    waypoints: ``(W, 3)`` positions of the first IK site (the tool: ``hand`` or
      ``pen_tip``) in the object's frame, m; minimum-jerk straight segments between them.
    times: time of each waypoint, s (increasing).
  """

  duration: float = 12.0
  waypoints: list[list[float]] = dataclasses.field(default_factory=lambda: [
      [0.02, -0.02, 0.25], [0.02, -0.02, 0.181], [-0.1, -0.02, 0.181], [-0.16, -0.02, 0.22],
      [-0.151, -0.02, 0.12], [-0.151, -0.02, -0.02], [-0.2, -0.02, -0.02],
      [-0.2, -0.02, -0.02]])
  times: list[float] = dataclasses.field(
      default_factory=lambda: [0.0, 1.5, 4.0, 5.0, 6.0, 10.0, 11.0, 12.0])


@dataclasses.dataclass
class IKConfig:
  """Damped-least-squares IK of the path (:func:`mjx_musc.protocol.ik.solve_ik`).

  Attributes:
    sites: sites placed on the path; the first is the tool, the others hold it in an
      orientation (e.g. ``[pen_tip, hand]``: the hand behind the pen's tip).
    offsets: per site, its target's offset from the path point in the object's frame, m.
    weights: per site, the weight of its error.
    tolerance: per site, the largest miss before a target counts as unreachable, m.
    rest: rest posture of the null-space term as fractions of each joint's posture range
      (``null``: the middle).
    damping: ``λ`` of the damped least squares, m.
    rest_gain: ``α`` of the null-space pull toward ``rest``.
    iterations: iterations per path point.
  """

  sites: list[str] = dataclasses.field(default_factory=lambda: ["hand"])
  offsets: list[list[float]] = dataclasses.field(default_factory=lambda: [[0.0, 0.0, 0.0]])
  weights: list[float] = dataclasses.field(default_factory=lambda: [1.0])
  tolerance: list[float] = dataclasses.field(default_factory=lambda: [0.002])
  rest: list[float] | None = None
  damping: float = 0.02
  rest_gain: float = 0.05
  iterations: int = 60


@dataclasses.dataclass
class GuideConfig:
  """The simulated human's guidance during teaching: an impedance hand at
  ``body.force_site`` pulling it toward a modified path (:class:`mjx_musc.sim.human.ImpedanceHand`).

  Attributes:
    shape: ``press``: the planned path pushed ``depth`` beyond the surface along
      ``normal`` (wiping: onto the vertical face); ``circle``: a circle of ``radius``
      about ``center`` in the plane of ``axes``, ``depth`` beyond the surface (drawing).
    hold: ``[take hold, let go]`` times, s; a circle is traced once in this window.
    normal: into the surface, in the object's frame (unit vector).
    depth: ``[low, high]`` m, per variation uniform: how far beyond the surface the hand
      pulls (the pressing force).
    stiffness: ``[low, high]`` N/m, per variation uniform.
    damping: N·s/m.
    max_force: norm limit of the guiding force, N.
    center: circle centre on the surface, object frame, m.
    radius: circle radius, m.
    axes: two unit vectors spanning the circle's plane, object frame.
    start_angle_deg: angle of the circle's first point (from ``axes[0]`` toward
      ``axes[1]``), degrees.
  """

  shape: Literal["press", "circle"] = "press"
  hold: list[float] = dataclasses.field(default_factory=lambda: [5.6, 10.4])
  normal: list[float] = dataclasses.field(default_factory=lambda: [1.0, 0.0, 0.0])
  depth: list[float] = dataclasses.field(default_factory=lambda: [0.02, 0.04])
  stiffness: list[float] = dataclasses.field(default_factory=lambda: [600.0, 1200.0])
  damping: float = 10.0
  max_force: float = 50.0
  center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
  radius: float = 0.04
  axes: list[list[float]] = dataclasses.field(
      default_factory=lambda: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
  start_angle_deg: float = -135.0


@dataclasses.dataclass
class VariationConfig:
  """Random variations of the task, one draw per variation (the robot plans on the
  nominal object pose; the teacher and the physics see the varied one).

  Attributes:
    position: half-widths of the uniform offset of the object's position (x, y, z), m.
    position_center: the mean of that offset (x, y, z), m, world axes like ``position``
      (where the object stands on average minus its nominal pose: a systematic pose or
      body-model error the plan does not know; ``[0, 0, 0]``: centred on the plan).
    yaw_deg: half-width of the uniform rotation of the object about the vertical, deg.
  """

  position: list[float] = dataclasses.field(default_factory=lambda: [0.015, 0.01, 0.01])
  position_center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
  yaw_deg: float = 2.0


def check_path(p: TaskPathConfig, where: str) -> None:
  """Range checks of the tool path."""
  check_positive(f"{where}.duration", p.duration)
  if not p.waypoints or any(len(w) != 3 for w in p.waypoints):
    raise ConfigError(f"{where}.waypoints: expected a list of [x, y, z] points, got "
                      f"{p.waypoints}")
  if len(p.times) != len(p.waypoints):
    raise ConfigError(f"{where}.times: expected {len(p.waypoints)} times (one per "
                      f"waypoint), got {len(p.times)}")
  if any(b <= a for a, b in zip(p.times, p.times[1:])) or p.times[0] < 0:
    raise ConfigError(f"{where}.times must increase from >= 0, got {p.times}")


def check_ik(k: IKConfig, where: str) -> None:
  """Range checks of the path's IK (names are checked against the scene when it loads)."""
  if not k.sites:
    raise ConfigError(f"{where}.sites: list at least the tool site")
  for key in ("offsets", "weights", "tolerance"):
    if len(getattr(k, key)) != len(k.sites):
      raise ConfigError(f"{where}.{key}: expected {len(k.sites)} entries (one per "
                        f"site of {where}.sites), got {len(getattr(k, key))}")
  for i, o in enumerate(k.offsets):
    check_vector(f"{where}.offsets[{i}]", o)
  for key in ("weights", "tolerance"):
    if any(v <= 0 for v in getattr(k, key)):
      raise ConfigError(f"{where}.{key} must be > 0, got {getattr(k, key)}")
  if k.rest is not None and (any(not 0 <= v <= 1 for v in k.rest)):
    raise ConfigError(f"{where}.rest: fractions of the posture range in [0, 1], got "
                      f"{k.rest}")
  check_positive(f"{where}.iterations", k.iterations)
  check_nonneg(f"{where}.damping", k.damping)
  check_nonneg(f"{where}.rest_gain", k.rest_gain)


def check_guide(g: GuideConfig, where: str) -> None:
  """Range checks of the teacher's guidance (its ``hold`` window against the path's
  duration is the experiment's check)."""
  if g.shape not in ("press", "circle"):
    raise ConfigError(f"{where}.shape must be 'press' or 'circle', got {g.shape!r}")
  check_vector(f"{where}.normal", g.normal, unit=True)
  check_pair(f"{where}.depth", g.depth, strict_low=False)
  check_pair(f"{where}.stiffness", g.stiffness, strict_low=False)
  check_nonneg(f"{where}.damping", g.damping)
  check_positive(f"{where}.max_force", g.max_force)
  if g.shape == "circle":
    check_positive(f"{where}.radius", g.radius)
    check_vector(f"{where}.center", g.center)
    if len(g.axes) != 2:
      raise ConfigError(f"{where}.axes: two unit vectors, got {g.axes}")
    for i, a in enumerate(g.axes):
      check_vector(f"{where}.axes[{i}]", a, unit=True)
    if abs(float(np.dot(g.axes[0], g.axes[1]))) > 1e-3:
      raise ConfigError(f"{where}.axes must be orthogonal, got {g.axes}")


def check_variation(v: VariationConfig, where: str) -> None:
  """Range checks of the random variations."""
  if len(v.position) != 3 or any(x < 0 for x in v.position):
    raise ConfigError(f"{where}.position: 3 half-widths >= 0 (m), got "
                      f"{v.position}")
  check_vector(f"{where}.position_center", v.position_center)
  check_nonneg(f"{where}.yaw_deg", v.yaw_deg)


class TaskExperiment(Protocol):
  """The task experiment's keys that these functions read: the ``experiment`` group of a
  task run (:class:`mjx_musc.runners.tasks.TaskExperimentConfig`)."""

  @property
  def kind(self) -> str: ...

  @property
  def seed(self) -> int: ...

  @property
  def n_variations(self) -> int: ...

  @property
  def methods(self) -> list[str]: ...

  @property
  def masked_methods(self) -> list[str]: ...

  @property
  def masked_muscles(self) -> list[str]: ...

  @property
  def excluded_muscles(self) -> list[str]: ...

  @property
  def limiter(self) -> bool: ...

  @property
  def f_max(self) -> float | None: ...

  @property
  def body_model(self) -> str: ...

  @property
  def batch_size(self) -> int: ...

  @property
  def object(self) -> str: ...

  @property
  def window(self) -> list[float]: ...

  @property
  def contact_threshold(self) -> float: ...

  @property
  def path(self) -> TaskPathConfig: ...

  @property
  def ik(self) -> IKConfig: ...

  @property
  def guide(self) -> GuideConfig: ...

  @property
  def variation(self) -> VariationConfig: ...

  @property
  def mae(self) -> MAECheckpoint: ...


class TaskRun(Protocol):
  """The groups of a task run config that :func:`load_task` reads
  (:class:`mjx_musc.runners.tasks.TaskRunConfig`)."""

  @property
  def experiment(self) -> TaskExperiment: ...

  @property
  def body(self) -> BodyConfig: ...

  @property
  def controller(self) -> ControllerConfig: ...

  @property
  def realism(self) -> RealismConfig: ...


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


def load_task(cfg: TaskRun) -> TaskSetup:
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
  # Converge on the first point from the rest posture (5× the iterations) before
  # following the path.
  sol = ik.solve_ik(body, targets, sites=exp.ik.sites, weights=exp.ik.weights,
                    theta_rest=rest, damping=exp.ik.damping, rest_gain=exp.ik.rest_gain,
                    iterations=exp.ik.iterations, first_iterations=5 * exp.ik.iterations)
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


def draw_variations(exp: TaskExperiment, setup: TaskSetup) -> Variations:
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


def guide_path(guide: GuideConfig, path_local: np.ndarray, times: np.ndarray, depth: float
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


def teacher(exp: TaskExperiment, setup: TaskSetup, var: Variations) -> human.ImpedanceHand:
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
    path_length: ``(V, 2, T, n)`` the hidden path lengths ``L(θ)`` of the original and the
      teaching rows, m (the physics check's tendon-path check).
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
  path_length: np.ndarray | None = None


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


def teach_and_reproduce_task(exp: TaskExperiment, setup: TaskSetup, model: BodyModel,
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
  # Each variation's own original without the teacher (rows 0 … v−1): the -O methods'
  # reference (its load cells and limiter state).
  measured = tuple(jnp.asarray(out[k][:v]) for k in ("f", "delta_l_e"))
  commands, names, terms = [], [], None
  for suffix, mask in setup.masks:
    group = methods if suffix == "" else masked
    rep = teaching.reproduction_commands(  # the terms once, for every mask
        group, model, setup.nominal, original, jnp.asarray(teach["l"]),
        jnp.asarray(teach["f"]), jnp.asarray(teach["delta_l_e"]), muscle_mask=mask,
        terms=terms, measured_original=measured)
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
                    E=E, original=original, seconds=seconds,
                    path_length=out["tendon_length"].reshape(
                        (2, v) + out["tendon_length"].shape[1:]).swapaxes(0, 1))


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


def task_metrics(exp: TaskExperiment, setup: TaskSetup, var: Variations, res: TaskResult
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


