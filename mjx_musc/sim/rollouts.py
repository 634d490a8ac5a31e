"""The protocol's one forward rollout function, on either engine.

Every forward, non-differentiated rollout of an experiment (MAE data, the original
motion, teachings, reproductions, tasks, sweep points, the ORACLE's final measurement)
goes through :func:`batch_rollout_chunks`, which steps the same muscle-unit law and
controller on one of two backends:

* ``"mjx"``: :func:`mjx_musc.sim.simulate.batch_rollout_chunks`, MJX in float32 under
  ``jit`` on any JAX device (the GPU path; sharded over local devices).
* ``"c"``: :class:`mjx_musc.sim.reference.BatchReference`, C MuJoCo in float64 stepped by
  ``mujoco.batch`` on every CPU core, the law and controller compiled into ``mj_step``
  as its control callback (:mod:`mjx_musc.sim.compiled_law`; in NumPy between steps
  where no C compiler is found, :func:`c_law`). No XLA compilation, so a CPU user's
  first run pays no compile for rollouts. Its recordings equal
  MJX's within the tolerances of ``tests/test_reference.py`` (the load-cell noise is
  drawn with ``jax.random`` exactly as the MJX rollout draws it) and are returned as
  float32, as MJX's are.

Gradients (ORACLE's descent, the tension solve through the MAE) never come here: they
stay in JAX. ``"auto"`` picks ``"c"`` where JAX runs on the CPU and ``"mjx"`` on a GPU
or TPU — the measured choice (``docs/benchmarks.md``, "CPU backend").
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Sequence

import jax
import mujoco
import numpy as np

from mjx_musc.sim import compiled_law, reference, simulate
from mjx_musc.sim.body import Body
from mjx_musc.errors import ConfigError
from mjx_musc.sim.params import BACKEND_CHOICES, SimParams
from mjx_musc.sim.params import ROLLOUT_BACKENDS as BACKENDS
from mjx_musc.sim.simulate import RolloutSpec, Scenario
#: Fewest simulations the C path steps together: the NumPy law's per-step overhead
#: (~0.3 ms a step, where the law is not compiled) is then spread over many simulations; one costs ~20 KB of ``MjData``,
#: so the MJX-oriented ``chunk`` (device memory) is no bound worth keeping below this.
C_MIN_CHUNK = 1024
#: Simulations allocated per ``mujoco.batch.Batch`` kept between calls (one per shape).
_BATCHES: dict[tuple[int, int], reference.BatchReference] = {}
_MAX_BATCHES = 4


def resolve_backend(name: str, *, platform: str | None = None) -> str:
  """``"mjx"`` or ``"c"`` for the config value ``name`` (``auto``: ``c`` on a CPU).

  Args:
    name: ``"mjx"``, ``"c"`` or ``"auto"``.
    platform: the JAX platform ``auto`` is decided by (default: ``jax.default_backend()``).

  Raises:
    ConfigError: for any other name.
  """
  if name not in BACKEND_CHOICES:
    raise ConfigError(f"backend: {name!r} is not one of {', '.join(BACKEND_CHOICES)}")
  if name == "auto":
    return "c" if (platform or jax.default_backend()) == "cpu" else "mjx"
  return name


def c_law() -> tuple[str, str]:
  """Where the C rollouts' muscle law runs here: ``("compiled", "")`` (inside
  ``mj_step``, :mod:`mjx_musc.sim.compiled_law`) or ``("numpy", why)`` (no C compiler:
  the same law in NumPy between steps, ~2× slower on 2 cores)."""
  lib, why = compiled_law.load()
  return ("compiled", "") if lib is not None else ("numpy", why)


def chunk_for(backend: str, chunk: int) -> int:
  """Rollouts per call on ``backend`` for the caller's ``chunk`` (``c``: at least
  :data:`C_MIN_CHUNK`)."""
  return int(chunk) if backend == "mjx" else max(int(chunk), C_MIN_CHUNK)


def c_batch(body: Body, nsim: int) -> reference.BatchReference:
  """The cached :class:`~mjx_musc.sim.reference.BatchReference` of ``nsim`` simulations of
  ``body`` on every usable CPU (allocating one takes ~0.1 s per 1 000 simulations)."""
  key = (id(body.mj_model), int(nsim))
  ref = _BATCHES.get(key)
  if ref is None or ref.body is not body:
    while len(_BATCHES) >= _MAX_BATCHES:
      _BATCHES.pop(next(iter(_BATCHES)))
    ref = _BATCHES[key] = reference.BatchReference(body, int(nsim), nthread=usable_cpus(),
                                                   noise="jax")
  return ref


def usable_cpus() -> int:
  """The CPUs this process may run on (its affinity: a Slurm allocation or ``taskset``,
  not the whole node's ``os.cpu_count()``)."""
  try:
    return len(os.sched_getaffinity(0))
  except (AttributeError, OSError):  # no affinity API (macOS)
    return os.cpu_count() or 1


@contextlib.contextmanager
def _mujoco_warnings_kept(into: list[str]):
  """C MuJoCo's warnings (a diverging simulation's "Nan, Inf or huge value in QACC")
  go into ``into`` instead of a ``MUJOCO_LOG.TXT`` in the working directory: the
  scenario is reported by its NaN, as on MJX, and the run writes nothing it did not say."""
  previous = mujoco.get_mju_user_warning()
  mujoco.set_mju_user_warning(into.append)
  try:
    yield
  finally:
    mujoco.set_mju_user_warning(previous)


def _c_rollout_chunks(body: Body, params: SimParams, scenarios: Scenario, spec: RolloutSpec,
                      *, batch: int, chunk: int, outputs: tuple[str, ...],
                      callback: Callable[[int, int], None] | None) -> dict[str, np.ndarray]:
  reference.check_c_support(body, spec)
  params = jax.tree.map(np.asarray, jax.device_get(params))
  scenarios = jax.tree.map(np.asarray, jax.device_get(scenarios))
  parts: list[dict[str, np.ndarray]] = []
  warnings: list[str] = []
  for start in range(0, batch, chunk):
    rows = slice(start, min(start + chunk, batch))
    take = lambda tree: jax.tree.map(lambda x: x[rows], tree)
    with _mujoco_warnings_kept(warnings):
      rec = c_batch(body, rows.stop - rows.start).rollout(take(params), take(scenarios), spec)
    parts.append({k: getattr(rec, k).astype(np.float32) for k in outputs})
    if callback is not None:
      callback(rows.stop, batch)
  return {k: np.concatenate([p[k] for p in parts]) for k in outputs}


def batch_rollout_chunks(body: Body, params: SimParams, scenarios: Scenario,
                         spec: RolloutSpec, *, chunk: int,
                         keep: Sequence[str] = ("theta",),
                         outputs: Sequence[str] | None = None,
                         time_chunk: int | None = None,
                         devices: Sequence[jax.Device] | None = None,
                         callback: Callable[[int, int], None] | None = None,
                         backend: str = "mjx") -> dict[str, np.ndarray]:
  """``B`` closed-loop rollouts in chunks of ``chunk`` on ``backend``.

  Arguments and result as :func:`mjx_musc.sim.simulate.batch_rollout_chunks`. With
  ``backend="c"``, :func:`chunk_for` simulations are stepped together on the CPU threads
  (the last chunk is not padded), ``time_chunk`` and ``devices`` have no effect
  (only keyframe-rate signals are kept, in host memory) and ``keep`` only checks names:
  the C path computes every signal at no extra cost.

  Args:
    backend: ``"mjx"`` or ``"c"`` (resolve ``"auto"`` with :func:`resolve_backend`).

  Returns:
    ``{name: (B, T, ...) float32 NumPy array}`` for each of ``outputs`` (default ``keep``).

  Raises:
    ConfigError: for a bad backend, inputs of the wrong shape, or (``c``) a model the
      C path does not step as MJX does (:func:`mjx_musc.sim.reference.check_c_support`).
  """
  if backend not in BACKENDS:
    raise ConfigError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}"
                      + (" (resolve 'auto' with rollouts.resolve_backend)"
                         if backend == "auto" else ""))
  if backend == "mjx":
    return simulate.batch_rollout_chunks(body, params, scenarios, spec, chunk=chunk,
                                         keep=keep, outputs=outputs, time_chunk=time_chunk,
                                         devices=devices, callback=callback)
  batch, _, outputs = simulate.check_chunked_request(body, params, scenarios, spec,
                                                     chunk=chunk, keep=keep, outputs=outputs)
  return _c_rollout_chunks(body, params, scenarios, spec, batch=batch,
                           chunk=min(chunk_for(backend, chunk), batch), outputs=outputs,
                           callback=callback)


def recording(signals: dict[str, np.ndarray]) -> simulate.Recording:
  """A :class:`~mjx_musc.sim.simulate.Recording` of all signals from a
  :func:`batch_rollout_chunks` result with ``keep=ALL_SIGNALS``."""
  return simulate.Recording(**{k: signals[k] for k in ALL_SIGNALS})


#: Every :class:`~mjx_musc.sim.simulate.Recording` field.
ALL_SIGNALS: tuple[str, ...] = tuple(simulate.Recording.__dataclass_fields__)
