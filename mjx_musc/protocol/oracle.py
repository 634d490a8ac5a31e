"""ORACLE: the best reproduction that muscle-length replay can reach (a lower bound on ``E``).

Every method of the paper sends ``l_ref_t + Δl_t`` built from what the robot sensed. The
ORACLE cheats: it sees the hidden ``θ_data`` of the teaching and searches ``Δl`` directly,

    Δl* = argmin_Δl  E(Δl),   E(Δl) = mean_t ‖θ_data_t − θ_rep_t(l_ref + Δl)‖₂,

by gradient descent (Adam) through the differentiable MJX reproduction: the same rollout,
load-cell noise draws and limiter setting (off) as the methods' reproductions. What ALL
loses against the ORACLE is the method's; what the ORACLE still misses is out of reach of
any muscle-length replay through this controller (keyframe interpolation, the stiffness
control's reaction to noise, friction).

Reverse mode works here because the default arm has no constraint rows (joint limits are
penalty torques, friction is smooth; docs/design.md §7): the rollout is one ``lax.scan`` of
smooth steps. Each keyframe is rematerialised in the backward pass (``jax.checkpoint``),
so memory grows with ``T`` keyframe states, not ``T × 100`` physics steps. MJX's backward
pass can give a non-finite cotangent at isolated steps although every forward value and
every single-step Jacobian there is finite (seen on the default arm: one control tick in
a few hundred); :func:`finite_cotangent` zeroes such cotangents at keyframe boundaries
so one bad step does not poison the gradient of all earlier keyframes.

The descent starts from the best of the methods on each teaching (THETA too: it also
sends muscle lengths, ``Δl = CTRL(θ_est) − l_ref``) and keeps its best iterate. That
iterate is measured by the methods' rollout function (:func:`rollouts.batch_rollout_chunks`,
its rows in another batch layout, so equal up to float rounding: up to 0.06° of ``E`` on
the tests' small run, 0.25° on its most sensitive teaching's first iterate, 2026-12-17) and kept
only where it is below the start method's ``E`` as the run measured it (the
differentiated program's rounding can differ by tenths of a degree on a sensitive
teaching); elsewhere the ORACLE is that method's reproduction. So the ORACLE's ``E`` is
never above the best method's.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import pathlib
import time
import zipfile
import zlib
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from mjx_musc import runs
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, learned as learned_lib, teaching
from mjx_musc.sim import rollouts, simulate
from mjx_musc.sim.body import Body
from mjx_musc.errors import ConfigError
from mjx_musc.schema import check_count, check_positive
from mjx_musc.sim.params import SimParams


@dataclasses.dataclass
class OracleConfig:
  """The ORACLE (:mod:`mjx_musc.protocol.oracle`): ``Δl`` found by gradient descent through the
  differentiable reproduction with the hidden ``θ_data`` — the lower bound of muscle-length
  replay, reported beside the methods.

  Attributes:
    enabled: run it (costly: each step is a forward and a backward rollout).
    n_teachings: the first ``K`` teachings of each limiter setting get an ORACLE.
    steps: Adam steps per teaching.
    learning_rate_mm: Adam's step size on ``Δl``, mm (cosine-decayed).
    batch_size: reproductions per compiled call of the descent (memory).
    state_dir: a directory where the descent saves its state after every Adam step
      (``oracle_<config digest>.npz``) and resumes from when rerun with the same config:
      e.g. a descent longer than one call to a GPU, rerun with ``run.resume=true``.
      ``None``: not saved.
  """

  enabled: bool = False
  n_teachings: int = 4
  steps: int = 30
  learning_rate_mm: float = 0.05
  batch_size: int = 64
  state_dir: str | None = None


def check_oracle(o: OracleConfig, where: str, n_teachings: int) -> None:
  """Range checks of the ORACLE (when enabled), ``n_teachings``: the run's."""
  if not o.enabled:
    return
  check_count(f"{where}.n_teachings", o.n_teachings, n_teachings, "n_teachings")
  check_positive(f"{where}.steps", o.steps)
  check_positive(f"{where}.learning_rate_mm", o.learning_rate_mm)
  check_positive(f"{where}.batch_size", o.batch_size)
  if o.state_dir is not None and pathlib.Path(o.state_dir).expanduser().exists() and not (
      pathlib.Path(o.state_dir).expanduser().is_dir()):
    raise ConfigError(f"{where}.state_dir: {o.state_dir} exists and is not a directory")


Array = jax.Array


@dataclasses.dataclass(frozen=True)
class OracleSettings:
  """Static settings of the ORACLE's descent (hashed by ``jit``).

  Attributes:
    steps: Adam steps per teaching (each one forward + backward rollout).
    learning_rate_mm: Adam's step size on ``Δl``, mm (cosine-decayed to 10 % of it).
  """

  steps: int = 30
  learning_rate_mm: float = 0.05


def check_settings(settings: OracleSettings, where: str = "oracle") -> None:
  """Range checks of the descent's settings (``<where>.steps``, ``<where>.learning_rate_mm``);
  :func:`fit_delta_l` calls it before any compute."""
  if int(settings.steps) != settings.steps or settings.steps < 1:
    raise ConfigError(f"{where}.steps must be an integer >= 1, got {settings.steps}")
  check_positive(f"{where}.learning_rate_mm", settings.learning_rate_mm)


@jax.custom_vjp
def finite_cotangent(x):
  """Identity whose backward pass replaces non-finite cotangents by 0 (see module doc)."""
  return x


def _fc_fwd(x):
  return x, None


def _fc_bwd(_, ct):
  return (jax.tree.map(lambda c: jnp.where(jnp.isfinite(c), c, 0.0)
                       if jnp.issubdtype(c.dtype, jnp.floating) else c, ct),)


finite_cotangent.defvjp(_fc_fwd, _fc_bwd)


def smooth_error(theta_data: Array, theta_rep: Array, eps: float = 1e-6) -> Array:
  """``E`` in radians with the norm smoothed at 0 (``sqrt(‖·‖² + eps²)``) so its gradient
  exists everywhere; ``(..., T, n_joints)`` → ``(...)``."""
  sq = jnp.sum((theta_data - theta_rep) ** 2, axis=-1)
  return jnp.mean(jnp.sqrt(sq + eps * eps), axis=-1)


def reproduction_theta(model, data0, params: SimParams, scenario: simulate.Scenario,
                       spec: simulate.RolloutSpec) -> Array:
  """``θ_rep`` ``(T, n_joints)`` of one rollout, differentiable in reverse mode.

  The same physics as :func:`mjx_musc.sim.simulate.rollout`, one keyframe per scan step with
  the keyframe rematerialised in the backward pass.
  """
  state = simulate.rollout_start(model, data0, params, scenario, spec)

  @jax.checkpoint
  def keyframe(st, k):
    st = finite_cotangent(st)
    st, rec = simulate.rollout_segment(model, params, scenario, st, k, 1, spec)
    return st, rec.theta[0]

  _, theta = jax.lax.scan(keyframe, state, jnp.arange(spec.n_keyframes))
  return theta


@struct.dataclass
class OracleFit:
  """The descent's outcome per teaching row ``B``.

  Attributes:
    delta_l: ``(B, T, n)`` the best ``Δl`` found, m.
    loss: ``(B, steps)`` ``E`` of each iterate (before its update), degrees.
    best: ``(B,)`` the lowest of ``loss``, degrees.
  """

  delta_l: Array
  loss: Array
  best: Array


@struct.dataclass
class DescentState:
  """The descent's carry per row ``B`` between two Adam steps (what a resumed descent reads).

  Attributes:
    d_mm: ``(B, T, n)`` the current iterate ``Δl``, mm.
    opt_state: Adam's state (moments and step counts, leaves ``(B, ...)``).
    best_mm: ``(B, T, n)`` the best iterate so far, mm.
    best_rad: ``(B,)`` its ``E``, rad (``inf`` before the first step).
  """

  d_mm: Array
  opt_state: Any
  best_mm: Array
  best_rad: Array


def _adam(settings: OracleSettings) -> optax.GradientTransformation:
  """Adam on ``Δl`` in mm, its step size cosine-decayed to 10 % over ``settings.steps``."""
  lr = settings.learning_rate_mm
  return optax.adam(optax.cosine_decay_schedule(lr, settings.steps, alpha=0.1))


@functools.partial(jax.jit, static_argnames=("settings",))
def _descent_start(delta_init_mm: Array, settings: OracleSettings) -> DescentState:
  """The descent's state before its first step, per row of ``delta_init_mm (B, T, n)``."""
  opt = _adam(settings)
  return jax.vmap(lambda d0: DescentState(d_mm=d0, opt_state=opt.init(d0), best_mm=d0,
                                          best_rad=jnp.asarray(jnp.inf, d0.dtype)))(
      delta_init_mm)


@functools.partial(jax.jit, static_argnames=("spec", "settings"))
def _descent_step(model, data0, params: SimParams, scenarios: simulate.Scenario,
                  theta_data: Array, state: DescentState, spec: simulate.RolloutSpec,
                  settings: OracleSettings) -> tuple[DescentState, Array]:
  """One Adam step on every row: ``(state, E of the iterate before it (B,), rad)``."""
  opt = _adam(settings)

  def one(p, s, th, st: DescentState):
    def loss(d_mm):  # Δl in mm: Adam's step size then reads in mm
      s2 = s.replace(commands=s.commands + 1e-3 * d_mm)
      return smooth_error(th, reproduction_theta(model, data0, p, s2, spec))

    val, g = jax.value_and_grad(loss)(st.d_mm)
    ok = jnp.isfinite(val)
    better = ok & (val < st.best_rad)
    best_mm = jnp.where(better, st.d_mm, st.best_mm)
    best_rad = jnp.where(better, val, st.best_rad)
    g = jnp.where(ok & jnp.isfinite(g), g, 0.0)
    updates, opt_state = opt.update(g, st.opt_state)
    d = jnp.where(ok, optax.apply_updates(st.d_mm, updates), best_mm)  # a NaN iterate: back off
    return DescentState(d_mm=d, opt_state=opt_state, best_mm=best_mm, best_rad=best_rad), val

  return jax.vmap(one)(params, scenarios, theta_data, state)


# A resumed descent's inputs may differ from the saved one's by float rounding (the same
# run recomputed); a row beyond these is a teaching that came out otherwise (one of four
# GPU calls of the same run, 2026-12-22, computed the unpushed original slightly otherwise
# and its limiter-on teachings then differed by up to 1.2 rad; docs/results.md, ORACLE). Such
# rows go on from their iterate as a warm start with their best reset; more than half of
# them is another problem, refused.
RESUME_ATOL_RAD = 1e-3
RESUME_ATOL_M = 1e-5


#: Version of the saved descent's layout (``fit_delta_l``'s ``state_path``).
STATE_FORMAT = 1

#: The code that makes the descent's iterates, relative to the package: the simulation, the
#: batching it imports and this module. A saved descent records their digest
#: (:data:`CODE_DIGEST`) and one made by other code is refused: its iterates went another
#: way, and resuming would splice two. Whole files: an edited comment refuses too.
DESCENT_CODE = ("sim/*.py", "sim/*.c", "batching.py", "protocol/oracle.py")


def code_digest() -> str:
  """SHA-256 (16 hex digits) of the :data:`DESCENT_CODE` files' bytes now, in path order
  (plain files; not an editor's hidden ones)."""
  root = pathlib.Path(__file__).resolve().parents[1]
  h = hashlib.sha256()
  files = {p for pattern in DESCENT_CODE for p in root.glob(pattern)
           if p.is_file() and not p.name.startswith(".")}
  for path in sorted(files):
    h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
  return h.hexdigest()[:16]


#: :func:`code_digest` of the code this process imported (an edit during a descent must not
#: label the running code's iterates as the edited code's).
CODE_DIGEST = code_digest()


def _saved_descent(path: pathlib.Path, settings: OracleSettings, chunk: int,
                   theta_data: np.ndarray, delta_init: np.ndarray
                   ) -> tuple[dict[str, np.ndarray], np.ndarray]:
  """The arrays of a saved descent at ``path``, checked to be this descent's, and which
  rows ``(B,)`` bool have inputs beyond the tolerances (:data:`RESUME_ATOL_RAD`,
  :data:`RESUME_ATOL_M`; a value that became or stopped being NaN counts).

  Raises:
    ConfigError: naming ``experiment.oracle.state_dir``: an unreadable file, another
      layout, other settings, other code (:data:`CODE_DIGEST`) or shapes, or more than half
      of the rows beyond them.
  """
  where = "experiment.oracle.state_dir"
  try:
    with np.load(path, allow_pickle=False) as z:
      saved = {k: z[k] for k in z.files}
  except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
    raise ConfigError(f"{where}: {path} cannot be read as a saved ORACLE descent "
                      f"({type(e).__name__}: {e}); remove it or choose another state_dir") from None
  want = {"format": STATE_FORMAT, "steps": settings.steps,
          "learning_rate_mm": settings.learning_rate_mm, "chunk": chunk}
  for name, value in want.items():
    if name not in saved or not np.isclose(float(saved[name]), float(value)):
      got = saved[name].item() if name in saved else "none"
      raise ConfigError(f"{where}: {path} is a descent with {name}={got}, this one has "
                        f"{name}={value}; choose another state_dir or remove the file")
  code = str(saved["code"]) if "code" in saved else "unrecorded"
  if code != CODE_DIGEST:
    raise ConfigError(f"{where}: {path} was made by other code (digest {code}, this code "
                      f"{CODE_DIGEST}: mjx_musc/{{{','.join(DESCENT_CODE)}}}); its iterates "
                      "would not be this code's: remove the file to start again")
  b = theta_data.shape[0]
  far = np.zeros(b, bool)
  counts = []
  for name, x, tol in (("theta_data", theta_data, RESUME_ATOL_RAD),
                       ("delta_init", delta_init, RESUME_ATOL_M)):
    y = saved.get(name)
    if y is None or y.shape != x.shape:
      raise ConfigError(f"{where}: {path} is the descent of other teachings ({name}: shape "
                        f"{None if y is None else y.shape} against {x.shape}); choose another "
                        "state_dir or remove the file")
    close = np.isclose(y, x, rtol=0.0, atol=tol, equal_nan=True).reshape(b, -1).all(axis=1)
    diff = np.abs(y - x)
    counts.append(f"{name}: {int((~close).sum())} of {b} rows differ, max |difference| "
                  f"{float(np.nanmax(diff)) if np.isfinite(diff).any() else float('nan'):.3g}"
                  f" > {tol:g}")
    far |= ~close
  if far.mean() > 0.5:
    raise ConfigError(f"{where}: {path} is the descent of other teachings ("
                      + "; ".join(counts) + "); choose another state_dir or remove the file")
  return saved, far


def fit_delta_l(body: Body, params: SimParams, scenarios: simulate.Scenario, theta_data: Array,
                delta_init: Array, *, spec: simulate.RolloutSpec, settings: OracleSettings,
                chunk: int = 64, state_path: str | os.PathLike | None = None,
                say: Callable[[str], None] | None = None) -> OracleFit:
  """Search ``Δl`` per reproduction row by gradient descent on its ``E``.

  One compiled program makes one Adam step of ``chunk`` rows; the steps are a host loop,
  so the descent can save its state after each step and a rerun resume from it
  (``state_path``): a descent longer than one call to a machine (a GPU's 10 minutes at
  512 rows) goes on where the last call stopped, and gives the same iterates as one
  uninterrupted descent.

  Args:
    body: the simulated body.
    params: per-row simulated hardware (leaves ``(B, ...)``; the limiter off, as in
      every reproduction).
    scenarios: per-row reproduction scenarios whose ``commands`` are ``l_ref``
      (``(B, T, n)``, m): the ORACLE sends ``commands + Δl``.
    theta_data: ``(B, T, n_joints)`` the teachings' hidden joint angles, rad.
    delta_init: ``(B, T, n)`` starting ``Δl``, m.
    spec: rollout settings.
    settings: the descent's settings.
    chunk: rows per compiled call (memory: ``chunk × T`` keyframe states are kept).
    state_path: an NPZ the descent's state is saved to (atomically) after every step and
      resumed from when it exists: iterates, Adam's state, best iterates and losses of
      every row, and the steps done per chunk. It must be a descent with the same
      ``settings`` and ``chunk`` and, on at least half of the rows, the same inputs
      (``theta_data`` within :data:`RESUME_ATOL_RAD`, ``delta_init`` within
      :data:`RESUME_ATOL_M`). The other rows: in a chunk under way they go on from their
      saved iterate and Adam state with their best reset (their ``loss`` before the
      resume is of their old inputs); in a finished chunk they keep the best found on
      their old inputs (:func:`oracle_reproduction` measures it on the new ones and keeps
      it only where it beats the start method); in a chunk not started they start from
      this ``delta_init``. ``None``: nothing saved.
    say: progress printer (one line per step).

  Returns:
    The :class:`OracleFit` (host arrays).

  Raises:
    ConfigError: bad ``settings`` (:func:`check_settings`); a ``state_path`` that holds
      another descent (other settings, code, shapes, or more than half of the rows' inputs),
      naming ``experiment.oracle.state_dir``.
  """
  check_settings(settings)
  say = say or (lambda _: None)
  theta_data = np.asarray(theta_data, np.float32)
  delta_init = np.asarray(delta_init, np.float32)
  b = int(theta_data.shape[0])
  if b == 0:
    raise ValueError("fit_delta_l: no rows")
  chunk = min(chunk, b)
  n_pad = -(-b // chunk) * chunk  # the last chunk repeats its final row (valid input)
  idx = np.minimum(np.arange(n_pad), b - 1)
  n_chunks = n_pad // chunk
  path = None if state_path is None else pathlib.Path(state_path)
  saved, far = (_saved_descent(path, settings, chunk, theta_data, delta_init)
                if path is not None and path.exists() else (None, None))  # before any compute

  data0 = simulate.initial_data(body)
  start = jax.device_get(_descent_start(jnp.asarray(1e3 * delta_init[idx]), settings))
  leaves, treedef = jax.tree.flatten(start)
  leaves = [np.asarray(x).copy() for x in leaves]
  loss = np.full((n_pad, settings.steps), np.nan, np.float32)
  done = np.zeros(n_chunks, np.int64)
  if saved is None:
    if path is not None:
      say(f"      ORACLE: state -> {path} (new)")
  else:
    where = "experiment.oracle.state_dir"
    if str(saved.get("treedef", "")) != str(treedef) or any(
        saved.get(f"state_{i}", np.empty(0)).shape != x.shape
        or saved[f"state_{i}"].dtype != x.dtype for i, x in enumerate(leaves)):
      raise ConfigError(f"{where}: {path} holds a descent state of another structure (an "
                        "older optax or mjx_musc); remove it or choose another state_dir")
    loss, done = saved["loss"].copy(), saved["done"].copy()
    row_done = done[np.arange(n_pad) // chunk]  # (B_pad,) steps done by each row's chunk
    unstarted = row_done == 0  # this run's start, not the saved inputs' one
    leaves = [np.where(unstarted.reshape((-1,) + (1,) * (x.ndim - 1)), x,
                       saved[f"state_{i}"]).astype(x.dtype) for i, x in enumerate(leaves)]
    say(f"      ORACLE: resumed from {path} ({int(done.sum())} of "
        f"{n_chunks * settings.steps} chunk-steps done)")
    f_pad = far[idx]
    going = f_pad & (row_done > 0) & (row_done < settings.steps)
    if going.any():  # teachings that came out otherwise: a warm start, their best reset
      st = jax.tree.unflatten(treedef, leaves)
      st = st.replace(best_mm=np.where(going[:, None, None], st.d_mm, st.best_mm),
                      best_rad=np.where(going, np.inf, st.best_rad).astype(st.best_rad.dtype))
      leaves = [np.asarray(x) for x in jax.tree.leaves(st)]
    if far.any():
      n_going, n_done = int(going[:b].sum()), int((far & (row_done[:b] >= settings.steps)).sum())
      say(f"      ORACLE: {int(far.sum())} of {b} rows' teachings differ from the saved "
          f"descent's (beyond {RESUME_ATOL_RAD:g} rad or {RESUME_ATOL_M:g} m): {n_going} go "
          f"on from their iterate with their best reset, {n_done} finished keep the best "
          f"found on the old teaching, {int(far.sum()) - n_going - n_done} not started "
          "start from this run's")

  def save() -> None:
    """Every row's state, losses and steps done, atomically (a cut process leaves the last)."""
    runs.save_npz(path, {"format": STATE_FORMAT, "treedef": str(treedef),
                         "steps": settings.steps, "learning_rate_mm": settings.learning_rate_mm,
                         "chunk": chunk, "code": np.asarray(CODE_DIGEST),
                         "theta_data": theta_data, "delta_init": delta_init,
                         "loss": loss, "done": done,
                         **{f"state_{i}": x for i, x in enumerate(leaves)}})

  for c in range(n_chunks):
    if done[c] >= settings.steps:
      continue
    rows = idx[c * chunk:(c + 1) * chunk]
    sl = slice(c * chunk, (c + 1) * chunk)
    p, s = jax.tree.map(lambda x: jnp.asarray(x)[rows], (params, scenarios))
    th = jnp.asarray(theta_data[rows])
    for i in range(int(done[c]), settings.steps):
      t0 = time.perf_counter()
      # The state enters from the host at every step, as at the first: a step's output is
      # committed to its device and would key a second compile of the step (80 s on a GPU).
      state = jax.tree.unflatten(treedef, [jnp.asarray(x[sl]) for x in leaves])
      state, val = _descent_step(body.mjx_model, data0, p, s, th, state, spec, settings)
      host = jax.device_get(state)
      for x, y in zip(leaves, jax.tree.leaves(host)):
        x[sl] = y
      loss[sl, i] = np.rad2deg(np.asarray(val))
      done[c] = i + 1
      if path is not None:
        save()
      real = slice(c * chunk, min((c + 1) * chunk, b))  # the padding left out
      say(f"      ORACLE chunk {c + 1}/{n_chunks} step {i + 1}/{settings.steps}: mean E "
          f"{float(np.nanmean(loss[real, i])):.3f} deg ({time.perf_counter() - t0:.1f} s)")
  final = jax.tree.unflatten(treedef, leaves)
  return OracleFit(delta_l=1e-3 * np.asarray(final.best_mm)[:b], loss=loss[:b],
                   best=np.rad2deg(np.asarray(final.best_rad))[:b])


@struct.dataclass
class OracleResult:
  """The ORACLE's reproductions of the first ``K`` teachings of each limiter setting.

  Attributes:
    delta_l: ``(L, K, T, n)`` its ``Δl``, m.
    delta_l_start: ``(L, K, T, n)`` the start method's ``Δl`` (commands − ``l_ref``), m.
    start_method: ``(L, K)`` index (into the methods) of the method whose commands the
      descent started from: the best of them on that teaching.
    kept_start: ``(L, K)`` the descent found nothing better, by the methods' rollout
      program, than its start: the ORACLE is then that method's reproduction.
    theta_rep: ``(L, K, T, n_joints)`` its reproductions, rad.
    error: its ``E`` (degrees), leaves ``(L, K, ...)``, measured by the methods'
      rollout program (the start method's own ``E`` where ``kept_start``).
    loss: ``(L, K, steps)`` the descent's ``E`` per iterate, degrees.
    seconds: wall time of the descent and of the evaluation, s.
  """

  delta_l: np.ndarray
  delta_l_start: np.ndarray
  start_method: np.ndarray
  kept_start: np.ndarray
  theta_rep: np.ndarray
  error: compensation.ReproductionError
  loss: np.ndarray
  seconds: dict[str, float]


def oracle_reproduction(body: Body, params: SimParams, result: teaching.TeachingResult,
                        pushes, methods: Sequence[compensation.Method], *,
                        model: BodyModel, nominal: SimParams, key: Array,
                        spec: simulate.RolloutSpec, n_teachings: int,
                        settings: OracleSettings, chunk: int = 64,
                        rollout_chunk: int = 4096, time_chunk: int | None = None,
                        muscle_mask: Array | None = None,
                        say: Callable[[str], None] | None = None,
                        backend: str = "mjx",
                        learned: learned_lib.LearnedCompensation | None = None,
                        state_path: str | os.PathLike | None = None) -> OracleResult:
  """The ORACLE on the first ``n_teachings`` teachings of a :func:`teach_and_reproduce` run.

  Args:
    body, params: the simulated body and hardware of that run.
    result: its :class:`~mjx_musc.protocol.teaching.TeachingResult` (one parameter point).
    pushes: its ``N`` pushes (their tree shapes and count).
    methods: its methods (in ``result``'s order).
    model, nominal: its body model and the robot's nominal constants (the methods'
      commands, so the descent can start from any of them).
    key: its noise key: the reproductions draw the same load-cell noise as the methods'.
    spec: its rollout settings.
    n_teachings: ``K ≤ N``.
    settings: the descent's settings.
    chunk: rows per compiled call of the descent.
    rollout_chunk: rows per call of the evaluation rollouts.
    time_chunk: keyframes per call of the evaluation rollouts (the run's
      ``experiment.time_chunk``; the descent itself rematerialises per keyframe).
    muscle_mask: the run's mask (the starting ``Δl`` is a method's, masked like it; the
      ORACLE itself moves every muscle).
    say: progress printer.
    backend: the engine of the evaluation rollouts (the run's: ``"mjx"`` or ``"c"``); the
      descent is differentiated, so it always runs in MJX.
    learned: its compensation network, when ``methods`` has ``LEARNED``.
    state_path: where the descent saves its state and resumes from
      (:func:`fit_delta_l`); ``None``: not saved.

  Raises:
    ConfigError: ``n_teachings`` outside ``[1, N]``; bad ``settings``; a ``state_path``
      holding another descent.
  """
  check_settings(settings)
  say = say or (lambda _: None)
  n_lim, n_teach = result.theta_rep.shape[:2]
  if not 1 <= n_teachings <= n_teach:
    raise ConfigError(f"oracle.n_teachings must be in [1, {n_teach}] (the run's "
                      f"teachings), got {n_teachings}")
  k = n_teachings
  rows = n_lim * k
  flat = lambda x: np.asarray(x).reshape((rows,) + np.shape(x)[2:])
  # Every method's commands on these teachings (THETA's too: it also sends muscle
  # lengths; the -O, -T methods and LEARNED from the teachings' data and originals), as Δl
  # from l_ref: the descent starts from the best of them per teaching.
  terms = jax.tree.map(lambda x: flat(np.asarray(x)[:, :k]), result.terms)  # (L·K, T, ...)
  data = {s: jnp.asarray(flat(np.asarray(result.teaching[s])[:, :k]))
          for s in ("l", "f", "delta_l_e")}
  measured = tuple(jnp.asarray(teaching.teaching_row_originals(result.original_sensed[s], k))
                   for s in ("f", "delta_l_e"))
  l_ref = np.asarray(result.original.l_ref)
  commands = np.asarray(teaching.reproduction_commands(
      methods, model, nominal, result.original, data["l"], data["f"], data["delta_l_e"],
      muscle_mask=muscle_mask, terms=terms, measured_original=measured,
      learned=learned).commands)  # (M, L·K, T, n)
  E = np.asarray(result.error.E)[:, :k]  # (L, K, M)
  start = np.argmin(np.where(np.isfinite(E), E, np.inf), axis=-1)  # (L, K)
  delta0 = commands[start.ravel(), np.arange(rows)] - l_ref  # (L·K, T, n)
  theta_data = np.asarray(result.teaching["theta"])[:, :k]  # (L, K, T, nj)

  # The methods' reproduction rows for these teachings, commands l_ref.
  row_params, row_scen = teaching.replay_rows(result.original, params, pushes, n_lim, k, key)

  t0 = time.perf_counter()
  say(f"      ORACLE: {rows} reproductions × {settings.steps} gradient steps")
  fit = fit_delta_l(body, row_params, row_scen, flat(theta_data), delta0, spec=spec,
                    settings=settings, chunk=chunk, state_path=state_path, say=say)
  t_fit = time.perf_counter() - t0

  t0 = time.perf_counter()
  # The descent ranks its iterates by the loss of its own differentiated program, whose
  # rounding can move a sensitive rollout by tenths of a degree of E (seen on the default
  # arm). Its best iterate is measured by the methods' rollout program and kept only if
  # below the start method's E as the run measured it; else the ORACLE is that method's
  # reproduction: never worse than the best of the methods.
  cmd = row_scen.commands + jnp.asarray(fit.delta_l)
  out = rollouts.batch_rollout_chunks(
      body, row_params, row_scen.replace(commands=cmd), spec, backend=backend,
      chunk=min(rollout_chunk, rows),  # a chunk pads to its size: no more than the rows
      time_chunk=time_chunk, keep=teaching.TEACHING_SIGNALS, outputs=("theta",))
  theta_fit = np.asarray(out["theta"])  # (L·K, T, nj)
  e_fit = np.asarray(compensation.reproduction_error(flat(theta_data), theta_fit).E)
  e_start = np.take_along_axis(E, start[..., None], axis=-1).ravel()  # (L·K,)
  kept_start = ~(e_fit < e_start)  # a NaN descent compares False: keep the start
  theta_start = np.take_along_axis(np.asarray(result.theta_rep)[:, :k],
                                   start[:, :, None, None, None], axis=2)[:, :, 0]
  pick = lambda a, b: np.where(kept_start.reshape((rows,) + (1,) * (np.ndim(a) - 1)), b, a)
  delta_l = pick(np.asarray(fit.delta_l), delta0)
  theta_rep = pick(theta_fit, flat(theta_start)).reshape(theta_data.shape)
  error = jax.tree.map(np.asarray, compensation.reproduction_error(theta_data, theta_rep))
  unflat = lambda x: np.asarray(x).reshape((n_lim, k) + np.shape(x)[1:])
  return OracleResult(delta_l=unflat(delta_l), delta_l_start=unflat(delta0), start_method=start, kept_start=unflat(kept_start),
                      theta_rep=theta_rep, error=error, loss=unflat(fit.loss),
                      seconds={"descent": t_fit, "evaluation": time.perf_counter() - t0})
