"""Multi-demonstration reproduction (the paper's future work, §V).

A human rarely pushes the same way twice. Here one *correction* (one of the run's random
pushes, the intended modification) is taught ``D_max`` times; demonstration ``j`` of
correction ``c`` jitters the push — force magnitude ``× (1 + σ_f ε)``, direction turned by
about ``σ_dir``, start shifted by ``σ_t ε``, wobble phases drawn anew — and draws its own
load-cell noise. The first ``D`` demonstrations are combined into one compensation by
averaging their terms,

    Δl_x(D) = (1/D) Σ_{j<D} Δl_x,j   (x = e, h, s),    θ_est(D) = (1/D) Σ_{j<D} θ_est,j,

(THETA: CTRL of the averaged ``θ_est``), and ``E`` is measured against the *intended*
correction: the teaching of the unjittered push (hidden ``θ``, never seen by the robot).
The demonstrations are nested (``D = 2`` uses the first two of ``D = 4``), so the curve
``E(D)`` is paired across ``D``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc.errors import ConfigError
from mjx_musc.model.body_model import BodyModel
from mjx_musc.protocol import compensation, teaching
from mjx_musc.sim import human, rollouts, simulate
from mjx_musc.sim.body import Body
from mjx_musc.schema import check_count, check_nonneg
from mjx_musc.sim.params import SimParams


@dataclasses.dataclass
class DemonstrationsConfig:
  """Multi-demonstration reproduction (:mod:`mjx_musc.protocol.demonstrations`, the paper's future
  work): each of ``n_corrections`` corrections is taught ``max(counts)`` times, each time
  with the human's force, direction and timing jittered and fresh load-cell noise; the
  first ``D`` demonstrations are combined into one compensation for every ``D`` in
  ``counts``, and ``E`` is measured against the intended correction (its unjittered
  teaching).

  Attributes:
    enabled: run it.
    n_corrections: corrections (the first of the run's pushes).
    counts: numbers of demonstrations ``D`` combined.
    methods: the methods reproduced from the combined data.
    limiter: the limiter setting of the demonstrations.
    force_jitter: relative standard deviation of a demonstration's push force.
    direction_jitter_deg: standard deviation of its push direction, deg.
    timing_jitter: standard deviation of its push start, s.
  """

  enabled: bool = False
  n_corrections: int = 8
  counts: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 4, 8])
  methods: list[str] = dataclasses.field(default_factory=lambda: ["ALL", "NONE", "THETA"])
  limiter: bool = False
  force_jitter: float = 0.15
  direction_jitter_deg: float = 10.0
  timing_jitter: float = 0.1


def check_demonstrations(d: DemonstrationsConfig, where: str, n_teachings: int) -> None:
  """Range checks of the multi-demonstration stage (when enabled)."""
  if not d.enabled:
    return
  check_count(f"{where}.n_corrections", d.n_corrections, n_teachings, "n_teachings")
  if (not d.counts or any(int(c) != c or c < 1 for c in d.counts)
      or list(d.counts) != sorted(set(d.counts))):
    raise ConfigError(f"{where}.counts must be increasing positive "
                      f"integers, got {d.counts}")
  try:
    compensation.get_methods(d.methods)
  except ConfigError as err:
    raise ConfigError(f"{where}.methods: {err}") from None
  compensation.check_paper_references(d.methods, f"{where}.methods",
                                      "the demonstrations stage")
  for key in ("force_jitter", "direction_jitter_deg", "timing_jitter"):
    check_nonneg(f"{where}.{key}", getattr(d, key))


Array = jax.Array


def jitter_pushes(pushes: human.PushProfile, key: Array, n_demos: int, *, horizon: float,
                  force_jitter: float, direction_jitter_deg: float, timing_jitter: float
                  ) -> human.PushProfile:
  """``n_demos`` jittered demonstrations of each of ``C`` pushes, rows ``(C · n_demos)``
  ordered correction-major.

  Demonstration ``j`` of correction ``c`` draws from ``fold_in(fold_in(key, c), j)``: it
  is the same whatever ``C`` and ``n_demos`` are.

  Args:
    pushes: ``C`` push profiles (leaves ``(C, K, ...)``).
    key: PRNG key.
    n_demos: ``D_max``.
    horizon: motion length, s (starts stay in ``[0, horizon − duration]``).
    force_jitter: ``σ_f``, relative standard deviation of each push's force.
    direction_jitter_deg: ``σ_dir``, deg: the direction moves by a normal vector of this
      standard deviation (per axis, radians of the unit direction) and is renormalised.
    timing_jitter: ``σ_t``, s.
  """
  n_c = int(np.shape(pushes.start)[0])
  sig_dir = np.deg2rad(direction_jitter_deg)

  def one(p: human.PushProfile, k: Array) -> human.PushProfile:
    ks = jax.random.split(k, 4)
    n_k = p.start.shape[0]
    scale = 1.0 + force_jitter * jax.random.normal(ks[0], (n_k,))
    scale = jnp.maximum(scale, 0.0)
    norm = jnp.linalg.norm(p.mean_force, axis=-1, keepdims=True)
    u = p.mean_force / jnp.maximum(norm, 1e-9)
    u = u + sig_dir * jax.random.normal(ks[1], u.shape)
    u = u / jnp.maximum(jnp.linalg.norm(u, axis=-1, keepdims=True), 1e-9)
    start = jnp.clip(p.start + timing_jitter * jax.random.normal(ks[2], (n_k,)), 0.0,
                     jnp.maximum(horizon - p.duration, 0.0))
    phase = jax.random.uniform(ks[3], p.wobble_phase.shape, maxval=2.0 * jnp.pi)
    return p.replace(start=start, mean_force=u * norm * scale[:, None],
                     wobble_amplitude=p.wobble_amplitude * scale[:, None, None],
                     wobble_phase=phase,
                     max_force=p.max_force * jnp.maximum(1.0, scale.max()))

  keys = jax.vmap(lambda c: jax.vmap(lambda j: jax.random.fold_in(jax.random.fold_in(key, c),
                                                                     j))(jnp.arange(n_demos)))(
      jnp.arange(n_c))  # (C, D, 2)
  rep = jax.tree.map(lambda x: jnp.repeat(x, n_demos, axis=0), pushes)
  return jax.vmap(one)(rep, keys.reshape(n_c * n_demos, -1))


def combine_terms(terms: compensation.CompensationTerms, counts: Sequence[int]
                  ) -> compensation.CompensationTerms:
  """Terms of the first ``D`` demonstrations averaged, for every ``D`` in ``counts``.

  Args:
    terms: leaves ``(C, D_max, T, ...)``.
    counts: the ``Q`` values of ``D`` (each ``≤ D_max``).

  Returns:
    Leaves ``(Q, C, T, ...)``.
  """
  return jax.tree.map(lambda x: jnp.stack([jnp.mean(x[:, :d], axis=1) for d in counts]), terms)


@struct.dataclass
class DemonstrationsResult:
  """Reproductions from ``D`` combined demonstrations, for ``D`` in ``counts``.

  Attributes:
    counts: ``(Q,)`` the numbers of demonstrations.
    theta_target: ``(C, T, n_joints)`` the intended corrections' teachings, rad.
    theta_demo: ``(C, D_max, T, n_joints)`` every demonstration's teaching, rad.
    demo_deviation: ``(C, D_max)`` each demonstration's mean ``‖θ_demo − θ_target‖``, deg:
      how far the human's repetitions stray from the intended correction.
    theta_rep: ``(Q, C, M, T, n_joints)`` reproductions, rad.
    error: ``E`` against ``theta_target``, leaves ``(Q, C, M, ...)``, degrees.
    seconds: wall time per stage, s.
  """

  counts: np.ndarray
  theta_target: np.ndarray
  theta_demo: np.ndarray
  demo_deviation: np.ndarray
  theta_rep: np.ndarray
  error: compensation.ReproductionError
  seconds: dict[str, float]


def teach_demonstrations(
    body: Body, params: SimParams, nominal: SimParams, model: BodyModel,
    original: teaching.Original, pushes: human.PushProfile,
    methods: Sequence[compensation.Method], *, counts: Sequence[int], limiter: bool,
    key: Array, spec: simulate.RolloutSpec, force_jitter: float, direction_jitter_deg: float,
    timing_jitter: float, chunk: int = 4096, muscle_mask: Array | None = None,
    say: Callable[[str], None] | None = None, backend: str = "mjx") -> DemonstrationsResult:
  """Teach ``C`` corrections ``max(counts)`` times each, reproduce from combined data.

  Args:
    body, params, nominal, model: as :func:`mjx_musc.protocol.teaching.teach_and_reproduce`.
    original: the original motion (one point: ``l_ref`` ``(T, n)``).
    pushes: the ``C`` intended corrections.
    methods: the methods reproduced from the combined demonstrations.
    counts: the numbers of demonstrations ``D`` combined (increasing).
    limiter: the limiter setting of the teachings.
    key: PRNG key of the jitter and the load-cell noise.
    spec: rollout settings.
    force_jitter, direction_jitter_deg, timing_jitter: :func:`jitter_pushes`.
    chunk: rollouts per compiled call.
    muscle_mask: muscles compensated (1) or left out (0).
    say: progress printer.
    backend: the rollouts' engine, ``"mjx"`` or ``"c"`` (:mod:`mjx_musc.sim.rollouts`).
  """
  say = say or (lambda _: None)
  seconds: dict[str, float] = {}
  counts = [int(c) for c in counts]
  n_c, d_max = int(np.shape(pushes.start)[0]), max(counts)
  k_jit, k_teach, k_orig, k_rep = jax.random.split(key, 4)
  demos = jitter_pushes(pushes, k_jit, d_max, horizon=spec.duration, force_jitter=force_jitter,
                        direction_jitter_deg=direction_jitter_deg, timing_jitter=timing_jitter)
  every = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), pushes, demos)
  points = jax.tree.map(lambda x: jnp.asarray(x)[None], params)
  one_pt = original.replace(l_ref=jnp.asarray(original.l_ref)[None])

  t0 = time.perf_counter()
  lim = np.asarray([float(limiter)], np.float32)
  row_params, row_scen = teaching.teaching_batch(one_pt, points, every, lim, k_teach, k_orig)
  n_rows = n_c * (1 + d_max)
  out = rollouts.batch_rollout_chunks(  # a chunk pads to its size: no more than the rows
      body, row_params, row_scen, spec, chunk=min(chunk, n_rows + 1),
      keep=teaching.TEACHING_SIGNALS, backend=backend,
      callback=lambda done, total: say(f"      demonstrations: {done}/{total} rollouts"))
  target = out["theta"][:n_c]
  demo = {k: v[n_c:n_rows] for k, v in out.items()}
  seconds["teaching"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  muscle_based = [m for m in methods if not m.joint_based][:1] or [compensation.METHODS["ALL"]]
  terms = teaching.reproduction_commands(
      muscle_based, model, nominal, original, jnp.asarray(demo["l"]), jnp.asarray(demo["f"]),
      jnp.asarray(demo["delta_l_e"])).terms
  shaped = jax.tree.map(lambda x: jnp.asarray(x).reshape((n_c, d_max) + x.shape[1:]), terms)
  combined = combine_terms(shaped, counts)  # (Q, C, T, ...)
  flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), combined)
  shape = demo["l"].shape[1:]
  dummy = jnp.zeros((len(counts) * n_c,) + shape, jnp.float32)  # shapes only: terms given
  commands = jax.device_get(teaching.reproduction_commands(
      methods, model, nominal, original, dummy, dummy, dummy, muscle_mask=muscle_mask,
      terms=flat).commands)  # (M, Q·C, T, n)
  seconds["compensation"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  rows = len(counts) * n_c
  # Correction c is reproduced under the same load-cell noise for every D (as every method
  # shares it), so E(D) - E(1) is paired: the counts enter as reproduction_batch's points
  # (whose rows share their teachings' keys), the corrections as its teachings.
  per_count = jax.tree.map(lambda x: jnp.repeat(x, len(counts), axis=0), points)
  row_params, row_scen = teaching.reproduction_batch(one_pt, per_count, commands, pushes, 1, k_rep)
  rep = rollouts.batch_rollout_chunks(
      body, row_params, row_scen, spec, chunk=min(chunk, rows * len(methods)),
      keep=teaching.TEACHING_SIGNALS, backend=backend,
      outputs=("theta",),
      callback=lambda done, total: say(f"      combined reproductions: {done}/{total}"))
  seconds["reproduction"] = time.perf_counter() - t0

  n_m = len(methods)
  theta_rep = rep["theta"].reshape((len(counts), n_c, n_m) + rep["theta"].shape[1:])
  theta_demo = demo["theta"].reshape((n_c, d_max) + demo["theta"].shape[1:])
  err = compensation.reproduction_error(target[None, :, None], theta_rep)
  dev = compensation.reproduction_error(target[:, None], theta_demo).E
  return DemonstrationsResult(
      counts=np.asarray(counts), theta_target=np.asarray(target), theta_demo=theta_demo,
      demo_deviation=np.asarray(dev), theta_rep=theta_rep,
      error=jax.tree.map(np.asarray, err), seconds=seconds)
