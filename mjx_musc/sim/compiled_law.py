"""The muscle-unit law and controller compiled to C, as MuJoCo's control callback.

:class:`mjx_musc.sim.reference.BatchReference` steps ``B`` simulations on
``mujoco.batch``'s threads. With the law in NumPy between physics steps, the Python and
NumPy overhead (~0.3 ms a step whatever ``B``) costs about as much as the physics of a
few hundred simulations on two cores. Here the same law (``muscle_law.c``: the
operations of :class:`~mjx_musc.sim.reference.NumpyLaw` and
``reference._Loop.physics_inputs``, float64) runs inside ``mj_step`` as ``mjcb_control``
(a C function installed through ctypes, which is what ``mujoco.batch`` accepts), so a
keyframe of 100 physics steps is one ``Batch.step(nstep=100)``: no Python between steps.

The source is compiled on first use with the system C compiler (``$CC``, else ``cc``)
against the headers of the installed ``mujoco`` wheel, into a per-user cache
(``$MJX_MUSC_BUILD_DIR``, else ``$XDG_CACHE_HOME/mjx_musc`` or ``~/.cache/mjx_musc``),
one library per source and MuJoCo version. Where no compiler works, :func:`load` says
why and the C rollouts run the NumPy law (the same trajectories within float64
rounding, slower); the run reports which one stepped (``metrics.json``
``rollout_law``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np

SOURCE = pathlib.Path(__file__).with_name("muscle_law.c")
#: ``MUSC_ABI`` of the source this module's :class:`MuscContext` mirrors.
ABI = 3

_d = ctypes.POINTER(ctypes.c_double)
_i = ctypes.POINTER(ctypes.c_int)
_i64 = ctypes.POINTER(ctypes.c_int64)


class MuscContext(ctypes.Structure):
  """``MuscContext`` of ``muscle_law.c``, field for field (the C side checks the size)."""

  _fields_ = (
      [(name, ctypes.c_int) for name in (
          "nsim", "n", "nj", "n_key", "n_push", "n_wobble", "n_rec", "substeps",
          "ticks_per_keyframe", "soft_joint_limits", "nuserdata")]
      + [(name, ctypes.c_double) for name in (
          "dt", "keyframe_dt", "joint_limit_stiffness", "joint_limit_damping")]
      + [(name, _i) for name in ("tendon_ids", "ctrl_ids", "qpos_adr", "dof_adr",
                                 "rec_sites")]
      + [(name, ctypes.c_int) for name in ("force_site", "force_body", "force_root")]
      + [(name, _d) for name in (
          "k1", "k2", "kd", "damping", "alpha", "max_step", "e_max", "stiffness", "f_bias",
          "f_max", "c_minus", "c_plus", "c_gain", "limiter_enabled", "joint_friction",
          "joint_friction_velocity", "tendon_friction", "tendon_friction_velocity",
          "sensor_noise_std", "sensor_bias", "force_scale", "joint_lo", "joint_hi",
          "commands", "push_start", "push_duration", "push_mean", "wobble_amplitude",
          "wobble_frequency", "wobble_phase", "push_max", "hand_target", "hand_stiffness",
          "hand_damping", "hand_max", "hand_start", "hand_stop", "noise")]
      + [("noise_first", ctypes.c_int64), ("noise_count", ctypes.c_int64)]
      + [(name, _d) for name in ("l", "delta_l_e", "tension", "target")]
      + [("step", _i64)]
      + [(name, _d) for name in ("obs_tension", "obs_theta", "obs_qvel", "obs_length",
                                 "obs_l", "obs_site_pos", "obs_ext")]
      + [("error", _i)]
  )


def build_dir() -> pathlib.Path:
  """Where the compiled library is cached."""
  if os.environ.get("MJX_MUSC_BUILD_DIR"):
    return pathlib.Path(os.environ["MJX_MUSC_BUILD_DIR"])
  cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
  return pathlib.Path(cache) / "mjx_musc"


def _compile(target: pathlib.Path) -> None:
  """Compile ``muscle_law.c`` to ``target`` (built beside it and renamed into place, so
  that concurrent processes never load a half-written library)."""
  cc = os.environ.get("CC") or "cc"
  if shutil.which(cc) is None:
    raise OSError(f"no C compiler ({cc!r} is not on PATH; set CC or install gcc)")
  include = pathlib.Path(mujoco.__file__).parent / "include"
  target.parent.mkdir(parents=True, exist_ok=True)
  fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
  os.close(fd)
  try:
    # No -ffast-math: the law must round as NumPy's float64 does.
    cmd = [cc, "-O2", "-fPIC", "-shared", "-std=c99", "-D_DEFAULT_SOURCE", "-I",
           str(include), str(SOURCE), "-o", tmp, "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
      raise OSError(f"{' '.join(cmd)} failed: {done.stderr.strip()[-400:]}")
    os.replace(tmp, target)
  finally:
    if os.path.exists(tmp):
      os.unlink(tmp)


@functools.cache
def _library() -> tuple[ctypes.CDLL | None, str]:
  source = SOURCE.read_bytes()
  key = hashlib.sha256(source + mujoco.__version__.encode()).hexdigest()[:16]
  target = build_dir() / f"muscle_law-{key}.so"
  try:
    if not target.exists():
      _compile(target)
    lib = ctypes.CDLL(str(target))
  except (OSError, subprocess.SubprocessError) as e:
    return None, str(e)
  lib.musc_abi.restype = ctypes.c_int
  lib.musc_context_size.restype = ctypes.c_int
  if lib.musc_abi() != ABI or lib.musc_context_size() != ctypes.sizeof(MuscContext):
    return None, (f"{target}: ABI {lib.musc_abi()} / context {lib.musc_context_size()} B, "
                  f"expected {ABI} / {ctypes.sizeof(MuscContext)} B")
  lib.musc_set_context.argtypes = [ctypes.POINTER(MuscContext)]
  lib.musc_set_context.restype = None
  return lib, ""


def load() -> tuple[ctypes.CDLL | None, str]:
  """The compiled law, compiling it on first use: ``(library, "")``, or ``(None, why)``
  where it cannot be built or loaded (then the caller steps the NumPy law)."""
  if os.environ.get("MJX_MUSC_C_LAW", "").lower() in ("0", "numpy", "off"):
    return None, "MJX_MUSC_C_LAW=0 (the NumPy law was asked for)"
  return _library()


def available() -> bool:
  """Whether the compiled law can be used here."""
  return load()[0] is not None


def _ptr(a: np.ndarray, ctype: Any) -> Any:
  return a.ctypes.data_as(ctypes.POINTER(ctype))


class LawContext:
  """The context of one C rollout: every array the callback reads or writes, kept
  alive here (contiguous ``float64`` / ``int32`` / ``int64`` copies).

  Args:
    law: the law's constants, ``(B, n)`` / ``(B, nj)`` / ``(B,)`` arrays
      (:class:`mjx_musc.sim.reference.NumpyLaw`).
    scen: batched float64 scenarios (``reference._batched_scenarios``).
    body_spec: the body's static indices.
    spec: the rollout's static settings.
    force_root: root body of the force body (``mjModel.body_rootid``).
    nuserdata: the model's ``nuserdata`` (its last slot holds the simulation index).
    l0, delta_l_e0, tension0: the controller's initial state, ``(B, n)``.
  """

  def __init__(self, law: Any, scen: Any, body_spec: Any, spec: Any, *, force_root: int,
               nuserdata: int, l0: np.ndarray, delta_l_e0: np.ndarray,
               tension0: np.ndarray):
    b, n = l0.shape
    nj = len(body_spec.qpos_adr)
    keep: list[np.ndarray] = []

    def dbl(x: Any, shape: tuple[int, ...]) -> Any:
      a = np.ascontiguousarray(np.broadcast_to(np.asarray(x, np.float64), shape))
      keep.append(a)
      return _ptr(a, ctypes.c_double)

    def ints(x: Any) -> Any:
      a = np.ascontiguousarray(np.asarray(x, np.int32).reshape(-1))
      keep.append(a)
      return _ptr(a, ctypes.c_int)

    p, h = scen.push, scen.hand
    n_key = int(scen.commands.shape[1])
    k_push = int(np.shape(p.start)[1])
    m_wob = int(np.shape(p.wobble_frequency)[2])
    n_rec = len(body_spec.record_site_ids)
    c = MuscContext(
        nsim=b, n=n, nj=nj, n_key=n_key, n_push=k_push, n_wobble=m_wob, n_rec=n_rec,
        substeps=int(spec.substeps), ticks_per_keyframe=int(spec.ticks_per_keyframe),
        soft_joint_limits=int(law.soft_joint_limits), nuserdata=int(nuserdata),
        dt=float(spec.dt), keyframe_dt=float(spec.keyframe_period),
        joint_limit_stiffness=float(law.joint_limit_stiffness),
        joint_limit_damping=float(law.joint_limit_damping),
        tendon_ids=ints(body_spec.tendon_ids), ctrl_ids=ints(body_spec.ctrl_ids),
        qpos_adr=ints(body_spec.qpos_adr), dof_adr=ints(body_spec.dof_adr),
        rec_sites=ints(body_spec.record_site_ids if n_rec else [0]),
        force_site=int(body_spec.force_site_id), force_body=int(body_spec.force_body_id),
        force_root=int(force_root))
    for name in ("k1", "k2", "kd", "damping", "alpha", "max_step", "e_max", "stiffness",
                 "f_bias", "f_max", "c_minus", "c_plus", "c_gain", "limiter_enabled",
                 "tendon_friction", "tendon_friction_velocity", "sensor_noise_std",
                 "sensor_bias"):
      setattr(c, name, dbl(getattr(law, name), (b, n)))
    c.joint_friction = dbl(law.joint_friction, (b, nj))
    c.joint_friction_velocity = dbl(law.joint_friction_velocity, (b, nj))
    c.force_scale = dbl(law.force_scale, (b,))
    c.joint_lo, c.joint_hi = dbl(law.joint_lo, (nj,)), dbl(law.joint_hi, (nj,))
    c.commands = dbl(scen.commands, (b, n_key, n))
    c.push_start = dbl(p.start, (b, k_push))
    c.push_duration = dbl(p.duration, (b, k_push))
    c.push_mean = dbl(p.mean_force, (b, k_push, 3))
    c.wobble_amplitude = dbl(p.wobble_amplitude, (b, k_push, m_wob, 3))
    c.wobble_frequency = dbl(p.wobble_frequency, (b, k_push, m_wob))
    c.wobble_phase = dbl(p.wobble_phase, (b, k_push, m_wob, 3))
    c.push_max = dbl(p.max_force, (b,))
    c.hand_target = dbl(h.target, (b, int(np.shape(h.target)[1]), 3))
    for name, value in (("hand_stiffness", h.stiffness), ("hand_damping", h.damping),
                        ("hand_max", h.max_force), ("hand_start", h.start),
                        ("hand_stop", h.stop)):
      setattr(c, name, dbl(value, (b,)))
    if int(np.shape(h.target)[1]) != n_key:
      raise ValueError(f"hand.target has {np.shape(h.target)[1]} keyframes, the commands "
                       f"{n_key}")
    # state and observations: written by the callback, read here
    f64 = lambda *s: np.zeros(s, np.float64)
    self.l, self.delta_l_e = np.array(l0, np.float64), np.array(delta_l_e0, np.float64)
    self.tension, self.target = np.array(tension0, np.float64), f64(b, n)
    self.step = np.zeros(b, np.int64)
    self.obs = dict(tension=f64(b, n), theta=f64(b, nj), qvel=f64(b, nj),
                    tendon_length=f64(b, n), l=f64(b, n), site_pos=f64(b, n_rec, 3),
                    external_force=f64(b, 3))
    self.error = np.zeros(b, np.int32)
    for name in ("l", "delta_l_e", "tension", "target"):
      setattr(c, name, _ptr(getattr(self, name), ctypes.c_double))
    c.step = _ptr(self.step, ctypes.c_int64)
    for name, key in (("obs_tension", "tension"), ("obs_theta", "theta"),
                      ("obs_qvel", "qvel"), ("obs_length", "tendon_length"), ("obs_l", "l"),
                      ("obs_site_pos", "site_pos"), ("obs_ext", "external_force")):
      setattr(c, name, _ptr(self.obs[key], ctypes.c_double))
    c.error = _ptr(self.error, ctypes.c_int)
    self._keep, self.c = keep, c
    self._noise: np.ndarray | None = None
    self.set_noise(np.zeros((1, b, n)), 0)

  def set_noise(self, block: np.ndarray, first_tick: int) -> None:
    """The load-cell noise ``N(0, 1)`` of ticks ``first_tick …``, ``(count, B, n)``."""
    self._noise = np.ascontiguousarray(block, np.float64)
    self.c.noise = _ptr(self._noise, ctypes.c_double)
    self.c.noise_first, self.c.noise_count = int(first_tick), int(block.shape[0])


_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


@contextlib.contextmanager
def installed(lib: ctypes.CDLL, context: LawContext) -> Iterator[None]:
  """``musc_control`` as ``mjcb_control`` with ``context`` for the block's duration; the
  previous callback and no context after it (also on error)."""
  previous = mujoco.get_mjcb_control()
  lib.musc_set_context(ctypes.byref(context.c))
  mujoco.set_mjcb_control(ctypes.cast(lib.musc_control, _CALLBACK))
  try:
    yield
  finally:
    mujoco.set_mjcb_control(previous)
    lib.musc_set_context(None)
