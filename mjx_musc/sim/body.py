"""A body = an MJCF model + a config naming its muscles and their unit parameters.

Any tendon-driven MJCF works with a config and no code: the muscles are spatial tendons
(default: all of them); actuators already on those tendons are replaced by one
force actuator per muscle (``gain 1``, unlimited), through which
:mod:`mjx_musc.sim.simulate` applies ``−f`` every physics step (tension pulls).

Joint ranges can be applied as smooth penalty torques in JAX instead of MuJoCo limit
constraints (``soft_joint_limits``): MJX then builds no constraint rows, which is about
2× faster (docs/design.md §7) and keeps reverse-mode gradients available.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import pathlib
from importlib import resources
from collections.abc import Sequence
from typing import Any

import jax
import mujoco
import numpy as np
from mujoco import mjx

from mjx_musc.errors import ConfigError
from mjx_musc.schema import to_dataclass

PACKAGED_MODELS = ("arm", "arm_box", "arm_whiteboard")

# Postures (degrees) the default arm holds against gravity with every tension within
# 20–400 N (checked by tests/test_body.py::test_reachable_postures_are_holdable); used for
# random reachable postures.
ARM_POSTURE_RANGE = {
    "shoulder_flex": [-10.0, 80.0], "shoulder_abd": [0.0, 45.0],
    "shoulder_rot": [-35.0, 35.0], "elbow_flex": [10.0, 115.0],
    "forearm_rot": [-40.0, 30.0]}


@dataclasses.dataclass
class MuscleUnitConfig:
  """Muscle-unit constants (SI). Defaults give 100 N at 2.4 mm and 300 N at 5.0 mm.

  See :class:`mjx_musc.sim.muscle.MuscleUnitParams` for the meaning of each field.
  """

  grommet_k1: float = 1.5e4
  grommet_k2: float = 2.0e7
  dyneema_k: float = 2.0e5
  damping: float = 50.0
  motor_time_constant: float = 0.02
  motor_speed_limit: float = 0.2
  motor_tension_limit: float = 600.0


@dataclasses.dataclass
class BodyConfig:
  """Which MJCF, which tendons are muscles, and their constants.

  Attributes:
    mjcf: a packaged model name (``arm``, ``arm_box``, ``arm_whiteboard``) or a path.
    muscles: tendon names that are muscles; ``None`` takes every spatial tendon.
    unit: muscle-unit constants shared by all muscles.
    unit_overrides: per-muscle overrides, ``{muscle: {field: value}}``.
    force_site: site where the simulated human applies force.
    record_sites: sites whose positions rollouts record.
    contact_geoms: geoms whose total contact normal force rollouts record.
    soft_joint_limits: apply joint ranges as penalty torques in JAX (limited joints
      become unlimited in MuJoCo); ``False`` keeps MuJoCo's limit constraints.
    joint_limit_stiffness: penalty stiffness beyond the range, N·m/rad.
    joint_limit_damping: penalty damping beyond the range, N·m·s/rad.
    posture_range: ``{joint: [lo, hi]}`` in degrees for random reachable postures;
      joints not named use their MJCF range shrunk by 10 % at each end. ``None``
      takes :data:`ARM_POSTURE_RANGE` for the packaged arm models.
  """

  mjcf: str = "arm"
  muscles: list[str] | None = None
  unit: MuscleUnitConfig = dataclasses.field(default_factory=MuscleUnitConfig)
  unit_overrides: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
  force_site: str = "hand"
  record_sites: list[str] = dataclasses.field(default_factory=lambda: ["hand"])
  contact_geoms: list[str] = dataclasses.field(default_factory=list)
  soft_joint_limits: bool = True
  joint_limit_stiffness: float = 100.0
  joint_limit_damping: float = 2.0
  posture_range: dict[str, list[float]] | None = None


@dataclasses.dataclass(frozen=True)
class BodySpec:
  """Static (hashable) indices and constants of a loaded body, used under ``jit``."""

  muscle_names: tuple[str, ...]
  tendon_ids: tuple[int, ...]
  actuator_ids: tuple[int, ...]
  ctrl_ids: tuple[int, ...]  # where each muscle actuator's control sits in ``data.ctrl``
  joint_names: tuple[str, ...]
  qpos_adr: tuple[int, ...]  # hinge/slide joints, in joint order
  dof_adr: tuple[int, ...]
  joint_range: tuple[tuple[float, float], ...]  # rad; (−inf, inf) where none
  soft_joint_limits: bool
  joint_limit_stiffness: float
  joint_limit_damping: float
  force_site_id: int
  force_body_id: int
  record_site_ids: tuple[int, ...]
  contact_geom_ids: tuple[int, ...]
  posture_low: tuple[float, ...]  # rad
  posture_high: tuple[float, ...]
  n_mocap: int = 0  # mocap bodies (scene objects a scenario may place)
  # Nothing to add to the bias force at rest (no springs, gravity compensation, equality,
  # limit or contact constraint): the holding torque is gravity alone (body_model).
  rest_torque_is_gravity: bool = False

  @property
  def n_muscles(self) -> int:
    return len(self.tendon_ids)


@dataclasses.dataclass(frozen=True, eq=False)
class Body:
  """A loaded body: the compiled C model, its MJX copy, and the static spec.

  A JAX pytree whose static part is ``spec`` (hashed by value) and whose data is
  ``mjx_model`` (its arrays traced; MJX hashes its NumPy fields by content): pass a body
  to a jitted function as an ordinary argument, and two equal bodies (``load_body``
  called twice) share every compiled program. ``config``, ``mj_model`` and ``unit`` are
  host data: carried through ``tree_map``/``device_put`` but not compared, and under a
  trace (the body's leaves tracers) replaced by placeholders that raise when read, so no
  program can bake them in. Not hashable, so it cannot be a static ``jit`` argument.
  """

  config: BodyConfig
  mj_model: mujoco.MjModel
  mjx_model: mjx.Model
  spec: BodySpec
  unit: dict[str, np.ndarray]  # per-muscle MuscleUnitConfig fields, (n,) float64

  __hash__ = None  # type: ignore[assignment]  # traced data: never a static argument

  @property
  def n_muscles(self) -> int:
    return self.spec.n_muscles


class _HostData:
  """A body's host fields in its pytree structure: compared equal to any other, so the
  structure (and a ``jit`` cache key) depends on the spec alone."""

  __slots__ = ("config", "mj_model", "unit")

  def __init__(self, config: Any, mj_model: Any, unit: Any):
    self.config, self.mj_model, self.unit = config, mj_model, unit

  def __eq__(self, other: object) -> bool:
    return isinstance(other, _HostData)

  def __hash__(self) -> int:
    return 0


class _NotUnderTrace:
  """What a host field of a traced :class:`Body` reads as: any use raises."""

  __slots__ = ("_field",)

  def __init__(self, field: str):
    object.__setattr__(self, "_field", field)

  def _fail(self, *_: Any, **__: Any) -> Any:
    raise TypeError(f"Body.{self._field} is host data, not available where the body is "
                    "traced (under jit): read body.spec (static) or body.mjx_model (traced)")

  def __getattr__(self, name: str) -> Any:
    if name.startswith("__"):  # copy, pickle, … probing for protocols
      raise AttributeError(name)
    return self._fail()

  __getitem__ = __iter__ = __len__ = __call__ = _fail

  def __repr__(self) -> str:
    return f"<Body.{self._field}: host data, not available under a trace>"


def _body_flatten(body: Body):
  return ((jax.tree_util.GetAttrKey("mjx_model"), body.mjx_model),), (
      body.spec, _HostData(body.config, body.mj_model, body.unit))


def _body_unflatten(aux: tuple[BodySpec, _HostData], children: Sequence[Any]) -> Body:
  spec, host = aux
  (mjx_model,) = children
  traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(mjx_model))
  fields = ({f: _NotUnderTrace(f) for f in _HostData.__slots__} if traced else
            {f: getattr(host, f) for f in _HostData.__slots__})
  body = object.__new__(Body)
  for name, value in dict(fields, mjx_model=mjx_model, spec=spec).items():
    object.__setattr__(body, name, value)
  return body


jax.tree_util.register_pytree_with_keys(Body, _body_flatten, _body_unflatten)


def resolve_mjcf(mjcf: str) -> pathlib.Path:
  """Path of a packaged model name or of a user file; a clear error if missing."""
  if mjcf in PACKAGED_MODELS:
    return pathlib.Path(str(resources.files("mjx_musc") / "assets" / f"{mjcf}.xml"))
  path = pathlib.Path(mjcf).expanduser()
  if not path.is_file():
    raise ConfigError(f"body.mjcf: file not found: {path} (packaged models: "
                      f"{', '.join(PACKAGED_MODELS)})")
  return path


def _suggest(name: str, options: list[str]) -> str:
  close = difflib.get_close_matches(name, options, n=3)
  return f" (did you mean {', '.join(close)}?)" if close else ""


def available(options: Sequence[str], limit: int = 10) -> str:
  """``"a, b, c"`` — the names that exist, the first ``limit`` of them and a count."""
  names = [o for o in options if o]
  if not names:
    return "none"
  head = ", ".join(names[:limit])
  return head + (f", … ({len(names)} in all)" if len(names) > limit else "")


def unknown_name(field: str, kind: str, name: str, options: Sequence[str], *,
                 where: str = "") -> ConfigError:
  """The error for a name that is not in the model: the close matches and what exists.

  ``where`` (e.g. ``" in arm.xml"``) follows the name."""
  options = [o for o in options if o]
  return ConfigError(f"{field}: unknown {kind} {name!r}{where}{_suggest(name, options)}; "
                     f"the model's {kind}s: {available(options)}")


_OBJ_COUNT = {mujoco.mjtObj.mjOBJ_SITE: "nsite", mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
              mujoco.mjtObj.mjOBJ_TENDON: "ntendon", mujoco.mjtObj.mjOBJ_JOINT: "njnt"}


def names_of(m: mujoco.MjModel, obj: mujoco.mjtObj) -> list[str]:
  """The names of every site, geom, tendon or joint of ``m`` ('' where unnamed)."""
  return [mujoco.mj_id2name(m, obj, k) or "" for k in range(getattr(m, _OBJ_COUNT[obj]))]


def site_names_for_people(m: mujoco.MjModel) -> list[str]:
  """Every site's name, those no tendon uses first (a hand, a fingertip, a pen tip: where
  a human pushes or a path is recorded), then the tendons' via points and side sites."""
  names = names_of(m, mujoco.mjtObj.mjOBJ_SITE)
  kind = np.asarray(m.wrap_type)
  geom_wrap = (kind == int(mujoco.mjtWrap.mjWRAP_SPHERE)) | (kind == int(mujoco.mjtWrap.mjWRAP_CYLINDER))
  on_tendon = ({int(i) for i in np.asarray(m.wrap_objid)[kind == int(mujoco.mjtWrap.mjWRAP_SITE)]}
               | {int(i) for i in np.asarray(m.wrap_prm)[geom_wrap] if i >= 0})  # side sites
  return ([n for i, n in enumerate(names) if i not in on_tendon]
          + [n for i, n in enumerate(names) if i in on_tendon])


def _name_id(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str, field: str, kind: str) -> int:
  i = mujoco.mj_name2id(m, obj, name)
  if i < 0:
    options = (site_names_for_people(m) if obj == mujoco.mjtObj.mjOBJ_SITE
               else names_of(m, obj))
    raise unknown_name(field, kind, name, options)
  return i


# What each installed muscle actuator is: a plain force actuator, ``force = ctrl`` (the
# rollout writes ``ctrl = −f``). Every field that decides the actuator's force is set here,
# so nothing is inherited from the MJCF's ``<default>`` classes (a default ``<muscle>``
# would otherwise give activation dynamics and no force; ``<position>`` a bias; …).
MUSCLE_ACTUATOR_FIELDS: dict[str, Any] = {
    "type": mujoco.mjtActuator.mjACTUATOR_GENERAL,
    "dyntype": mujoco.mjtDyn.mjDYN_NONE, "dynprm": [1.0] + [0.0] * 9,
    "gaintype": mujoco.mjtGain.mjGAIN_FIXED, "gainprm": [1.0] + [0.0] * 9,
    "biastype": mujoco.mjtBias.mjBIAS_NONE, "biasprm": [0.0] * 10,
    "actdim": 0, "actearly": 0,
    "ctrllimited": mujoco.mjtLimited.mjLIMITED_FALSE, "ctrlrange": [0.0, 0.0],
    "forcelimited": mujoco.mjtLimited.mjLIMITED_FALSE, "forcerange": [0.0, 0.0],
    "actlimited": mujoco.mjtLimited.mjLIMITED_FALSE, "actrange": [0.0, 0.0],
    "gear": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], "damping": [0.0, 0.0, 0.0], "armature": 0.0,
    "delay": 0.0, "nsample": 0, "interp": 0, "cranklength": 0.0,
    "lengthrange": [0.0, 0.0], "inheritrange": 0.0, "velrange": [0.0, 0.0],
    "ffrange": [0.0, 0.0], "ctrlspec": 0, "group": 0,
}


def install_muscle_actuators(spec: mujoco.MjSpec, muscles: Sequence[str]) -> None:
  """Replace the actuators on the muscle tendons by ``muscle:<name>`` force actuators
  (:data:`MUSCLE_ACTUATOR_FIELDS`, of the world's default class)."""
  for act in list(spec.actuators):
    if act.trntype == mujoco.mjtTrn.mjTRN_TENDON and act.target in muscles:
      spec.delete(act)
  for name in muscles:
    act = spec.add_actuator(name=f"muscle:{name}", target=name,
                            trntype=mujoco.mjtTrn.mjTRN_TENDON)
    act.classname = spec.default
    for key, value in MUSCLE_ACTUATOR_FIELDS.items():
      setattr(act, key, value)


def check_muscle_actuators(m: mujoco.MjModel, actuator_ids: Sequence[int],
                           path: pathlib.Path | str) -> None:
  """Check that every muscle actuator maps ``ctrl`` to force one to one.

  The compiled fields must be those of :data:`MUSCLE_ACTUATOR_FIELDS`, and one C MuJoCo
  ``mj_forward`` with ``ctrl = −1`` on the muscle actuators must give
  ``actuator_force = −1`` on each of them.

  Raises:
    ConfigError: naming the MJCF, the actuator and the field.
  """
  aid = np.asarray(actuator_ids, dtype=int)
  name = lambda i: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, int(i))
  expect = {
      "dyntype": (m.actuator_dyntype, 0), "gaintype": (m.actuator_gaintype, 0),
      "biastype": (m.actuator_biastype, 0), "ctrllimited": (m.actuator_ctrllimited, 0),
      "forcelimited": (m.actuator_forcelimited, 0), "actlimited": (m.actuator_actlimited, 0),
      "actnum (activation states)": (m.actuator_actnum, 0),
      "gainprm": (m.actuator_gainprm, [1.0] + [0.0] * 9), "biasprm": (m.actuator_biasprm, 0.0),
      "gear": (m.actuator_gear, [1.0, 0, 0, 0, 0, 0]), "damping": (m.actuator_damping, 0.0),
      "armature": (m.actuator_armature, 0.0), "delay": (m.actuator_delay, 0.0),
  }
  for field, (values, want) in expect.items():
    got = np.asarray(values)[aid]
    ok = np.all(np.isclose(got.reshape(len(aid), -1),
                           np.broadcast_to(np.asarray(want, float).reshape(1, -1),
                                           (len(aid), got.reshape(len(aid), -1).shape[1]))),
                axis=1)
    if not ok.all():
      i = aid[~ok][0]
      raise ConfigError(f"body.mjcf: {path}: muscle actuator {name(i)!r} compiled with "
                        f"{field} = {np.asarray(values)[i].tolist()} instead of {want} "
                        "(a <default> of the MJCF?); it would not apply the tension")
  d = mujoco.MjData(m)
  d.ctrl[:] = 0.0
  d.ctrl[np.asarray(m.actuator_ctrladr)[aid]] = -1.0
  mujoco.mj_forward(m, d)
  force = np.asarray(d.actuator_force)[aid]
  if not np.allclose(force, -1.0, rtol=0, atol=1e-9):
    i = aid[np.argmax(np.abs(force + 1.0))]
    raise ConfigError(f"body.mjcf: {path}: muscle actuator {name(i)!r} gives "
                      f"actuator_force {force[list(aid).index(i)]:g} for ctrl -1 (expected -1): "
                      "its ctrl does not map to tension one to one")


def _unit_table(cfg: BodyConfig, muscles: list[str]) -> dict[str, np.ndarray]:
  fields = [f.name for f in dataclasses.fields(MuscleUnitConfig)]
  table = {f: np.full(len(muscles), float(getattr(cfg.unit, f))) for f in fields}
  for muscle, over in (cfg.unit_overrides or {}).items():
    if muscle not in muscles:
      raise ConfigError(f"body.unit_overrides: {muscle!r} is not a muscle"
                        f"{_suggest(muscle, muscles)}")
    for key, value in over.items():
      if key not in table:
        raise ConfigError(f"body.unit_overrides.{muscle}: unknown field {key!r}"
                          f"{_suggest(key, fields)}")
      table[key][muscles.index(muscle)] = float(value)
  for key, values in table.items():
    if not np.all(np.isfinite(values)) or np.any(values <= 0):
      bad = [muscles[i] for i in np.where(~(values > 0))[0]]
      raise ConfigError(f"body.unit.{key} must be positive and finite (muscles: {bad})")
  return table


def load_body(cfg: BodyConfig | None = None) -> Body:
  """Load an MJCF, install one force actuator per muscle, and build the MJX model.

  Args:
    cfg: the body config; ``None`` loads the default arm.

  Returns:
    A :class:`Body`.

  Raises:
    ConfigError: naming the field or file at fault (missing file, unknown or
      non-spatial muscle, unknown site/geom/joint — listing the names that exist —,
      non-positive constants, a muscle actuator that does not apply ``ctrl`` as force).
  """
  cfg = cfg or BodyConfig()
  path = resolve_mjcf(cfg.mjcf)
  try:
    spec = mujoco.MjSpec.from_file(str(path))
    m0 = spec.compile()
  except Exception as e:  # mujoco raises ValueError with the parser's message
    raise ConfigError(f"body.mjcf: cannot load {path}: {e}") from e

  tendon_names = [mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_TENDON, i) or ""
                  for i in range(m0.ntendon)]
  spatial = [n for i, n in enumerate(tendon_names)
             if m0.tendon_num[i] and int(m0.wrap_type[m0.tendon_adr[i]]) != int(mujoco.mjtWrap.mjWRAP_JOINT)]
  muscles = list(cfg.muscles) if cfg.muscles is not None else spatial
  if not muscles:
    raise ConfigError(f"body.muscles: {path} has no spatial tendons to use as muscles")
  if len(set(muscles)) != len(muscles):
    raise ConfigError(f"body.muscles: repeated names in {muscles}")
  for name in muscles:
    if name not in tendon_names:
      raise unknown_name("body.muscles", "tendon", name, tendon_names, where=f" in {path}")
    if name not in spatial:
      raise ConfigError(f"body.muscles: tendon {name!r} is not a spatial tendon "
                        "(fixed tendons have no path length to elongate); the spatial "
                        f"tendons: {available(spatial)}")
  unit = _unit_table(cfg, muscles)

  install_muscle_actuators(spec, muscles)
  # The last userdata slot: a C rollout's simulation index (compiled_law, muscle_law.c).
  spec.nuserdata = spec.nuserdata + 1
  if cfg.soft_joint_limits:
    for j in spec.joints:
      j.limited = 0
  m = spec.compile()
  actuator_ids = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"muscle:{n}")
                       for n in muscles)
  check_muscle_actuators(m, actuator_ids, path)

  scalar_joints = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
  hinge = [j for j in range(m.njnt) if int(m.jnt_type[j]) in scalar_joints]
  if len(hinge) != m.njnt:
    raise ConfigError(f"body.mjcf: {path} has ball or free joints; mjx_musc bodies use "
                      "hinge and slide joints only")
  joint_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "" for j in hinge)
  ranges = []
  for j in hinge:
    lo, hi = m0.jnt_range[j]  # radians once compiled as limited
    has = bool(m0.jnt_limited[j]) and hi > lo
    ranges.append((float(lo), float(hi)) if has else (-np.inf, np.inf))
  posture_range = cfg.posture_range
  if posture_range is None:
    posture_range = ARM_POSTURE_RANGE if cfg.mjcf in PACKAGED_MODELS else {}
  for name in posture_range:
    if name not in joint_names:
      raise unknown_name("body.posture_range", "joint", name, list(joint_names))
  low, high = [], []
  for name, (lo, hi) in zip(joint_names, ranges):
    if name in posture_range:
      plo, phi = np.deg2rad(np.asarray(posture_range[name], dtype=float))
    elif np.isfinite(lo) and np.isfinite(hi):
      plo, phi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    else:
      plo, phi = -np.pi / 4, np.pi / 4
    low.append(float(plo))
    high.append(float(phi))

  force_site = _name_id(m, mujoco.mjtObj.mjOBJ_SITE, cfg.force_site, "body.force_site", "site")
  rec_sites = tuple(_name_id(m, mujoco.mjtObj.mjOBJ_SITE, s, "body.record_sites", "site")
                    for s in cfg.record_sites)
  con_geoms = tuple(_name_id(m, mujoco.mjtObj.mjOBJ_GEOM, g, "body.contact_geoms", "geom")
                    for g in cfg.contact_geoms)
  if cfg.joint_limit_stiffness < 0 or cfg.joint_limit_damping < 0:
    raise ConfigError("body.joint_limit_stiffness/joint_limit_damping must be >= 0")

  body_spec = BodySpec(
      muscle_names=tuple(muscles),
      tendon_ids=tuple(tendon_names.index(n) for n in muscles),
      actuator_ids=actuator_ids,
      ctrl_ids=tuple(int(np.asarray(m.actuator_ctrladr)[a]) for a in actuator_ids),
      joint_names=joint_names,
      qpos_adr=tuple(int(m.jnt_qposadr[j]) for j in hinge),
      dof_adr=tuple(int(m.jnt_dofadr[j]) for j in hinge),
      joint_range=tuple(ranges),
      soft_joint_limits=bool(cfg.soft_joint_limits),
      joint_limit_stiffness=float(cfg.joint_limit_stiffness),
      joint_limit_damping=float(cfg.joint_limit_damping),
      force_site_id=force_site,
      force_body_id=int(m.site_bodyid[force_site]),
      record_site_ids=rec_sites,
      contact_geom_ids=con_geoms,
      posture_low=tuple(low),
      posture_high=tuple(high),
      n_mocap=int(m.nmocap),
      rest_torque_is_gravity=_rest_torque_is_gravity(m),
  )
  return Body(config=cfg, mj_model=m, mjx_model=mjx.put_model(m), spec=body_spec, unit=unit)


def _rest_torque_is_gravity(m: mujoco.MjModel) -> bool:
  """Whether inverse dynamics at rest (``q̇ = q̈ = 0``) is the bias force ``qfrc_bias``
  alone: no joint or tendon springs or gravity compensation (``qfrc_passive``) and no
  equality, limit or contact rows (``qfrc_constraint``) to subtract."""
  springs = np.any(m.jnt_stiffness) or np.any(m.tendon_stiffness) or np.any(m.body_gravcomp)
  limits = m.neq > 0 or np.any(m.jnt_limited) or np.any(m.tendon_limited)
  contacts = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT) and (
      mjx.make_data(m)._impl.contact.dist.shape[0] > 0)
  return not (springs or limits or contacts)


def without_contacts(body: Body) -> Body:
  """The same body with contacts disabled (``mjDSBL_CONTACT``): no constraint rows.

  For work that must not touch a scene's objects, e.g. collecting a body model's training
  data in a scene whose box or whiteboard would otherwise be hit by random postures.
  """
  m = copy.deepcopy(body.mj_model)
  m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
  spec = dataclasses.replace(body.spec, contact_geom_ids=())
  return dataclasses.replace(body, mj_model=m, mjx_model=mjx.put_model(m), spec=spec)


def as_config(obj: Any) -> BodyConfig:
  """A :class:`BodyConfig` from a dataclass, dict or OmegaConf node."""
  if isinstance(obj, BodyConfig):
    return obj
  return to_dataclass(BodyConfig, obj, "body")


def mocap_poses(body: Body) -> tuple[np.ndarray, np.ndarray]:
  """The model's ``(n_mocap, 3)`` positions and ``(n_mocap, 4)`` orientations of its mocap
  bodies, in mocap-id order (as ``mjData.mocap_pos/quat``)."""
  m = body.mj_model
  ids = np.nonzero(m.body_mocapid >= 0)[0]
  ids = ids[np.argsort(m.body_mocapid[ids])]
  return np.array(m.body_pos[ids], np.float64), np.array(m.body_quat[ids], np.float64)
