"""Process-wide settings of a process that runs mjx_musc, set by its entry points.

Importing :mod:`mjx_musc` changes no global state. The entry points call
:func:`configure` once, before any computation:

* ``mjx-musc`` and ``mjx-musc-collect`` (:mod:`mjx_musc.cli`), before anything else;
* every run (:func:`mjx_musc.runners.lifecycle.start_run`), so a run started from a notebook
  or a test gets the same settings as one started by the CLI;
* ``benchmarks/*.py``, ``notebooks/*`` and ``tests/conftest.py``, first thing.

Settings:

* **Matmul precision** (``jax_default_matmul_precision``): ``"highest"`` unless the
  environment variable :data:`MATMUL_PRECISION_ENV` (``MJX_MUSC_MATMUL_PRECISION``) names
  another (``"default"``, ``"high"``, ...). JAX's default on NVIDIA GPUs rounds float32
  matmul inputs to TF32 (10 mantissa bits): on an H200 that put the main job's original
  motion 4.5° off θ_ref (1° on the CPU) through CTRL's ill-conditioned tension solve and
  the MAE's differences of lengths (docs/design.md §7). No effect on CPUs.
* **The persistent compilation cache** (``jax_compilation_cache_dir``), when a directory
  is given (``run.jax_cache_dir``) and no cache is set yet.
* **A quiet import of** ``mujoco.mjx``: it prints ``Failed to import warp`` /
  ``mujoco_warp`` on import where the optional MJX-Warp backend is absent; the project
  targets MJX's JAX implementation, so those lines are dropped (other lines pass). This
  works only before the first import of ``mujoco.mjx`` in the process, which is why the
  CLI calls :func:`configure` before it imports any runner.
"""

from __future__ import annotations

import contextlib
import io
import os
import pathlib
import sys

import jax

#: Environment variable that overrides the matmul precision (default ``"highest"``).
MATMUL_PRECISION_ENV = "MJX_MUSC_MATMUL_PRECISION"


def default_matmul_precision() -> str:
  """The precision :func:`configure` sets: ``$MJX_MUSC_MATMUL_PRECISION`` or ``"highest"``."""
  return os.environ.get(MATMUL_PRECISION_ENV, "highest")


def release_host_memory() -> bool:
  """Give the C heap's freed pages back to the system (``gc.collect()``, then glibc's
  ``malloc_trim(0)``); called after every run that goes through
  :func:`mjx_musc.runners.registry.run_experiment` (the CLI, multirun, notebooks, the
  experiment scripts that use it).

  Why: the C rollouts allocate and free their ``MjData`` and recording buffers in worker
  threads, and glibc keeps such freed memory in its per-thread arenas. A process running
  runs one after another (experiments/beyond.py, a notebook) then grows by ~15 MiB a run
  (the tests' small comparison on 2 cores; benchmarks/repeated_runs.py) although nothing
  leaks: after the trim its resident set is flat (1 055 → 1 061 MiB over 7 runs). A
  process that only grew failed to ``fork`` children late in a long evaluation (ENOMEM).

  Returns:
    whether glibc returned memory; False where there is no glibc (macOS: a no-op).
  """
  import ctypes
  import gc

  gc.collect()
  try:
    return bool(ctypes.CDLL("libc.so.6").malloc_trim(0))
  except (OSError, AttributeError):
    return False


def import_mjx_quietly() -> None:
  """Import ``mujoco.mjx`` with its ``Failed to import warp`` lines dropped.

  Only the first import prints; later calls (or a process that imported it already) do
  nothing visible.
  """
  if "mujoco.mjx" in sys.modules:
    return
  with contextlib.redirect_stdout(io.StringIO()) as out:
    from mujoco import mjx  # noqa: F401
  for line in out.getvalue().splitlines():
    if "import warp" not in line and "import mujoco_warp" not in line:
      print(line)


def _enable_compilation_cache(path: str | os.PathLike) -> None:
  """Turn on JAX's persistent compilation cache at ``path`` unless one is already set."""
  if jax.config.jax_compilation_cache_dir:
    return
  path = pathlib.Path(path).expanduser()
  path.mkdir(parents=True, exist_ok=True)
  jax.config.update("jax_compilation_cache_dir", str(path))
  jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def configure(*, matmul_precision: str | None = None,
              jax_cache_dir: str | os.PathLike | None = None,
              quiet_mjx_import: bool = True) -> None:
  """Set the process-wide settings of an mjx_musc process (module docstring).

  Idempotent; call it before the computation it should affect (jit caches its programs
  under the precision in force when they were traced).

  Args:
    matmul_precision: ``jax_default_matmul_precision``; ``None``:
      :func:`default_matmul_precision` (``$MJX_MUSC_MATMUL_PRECISION`` or
      ``"highest"``).
    jax_cache_dir: the persistent compilation cache (``None``: left as it is); a cache
      already set (e.g. by ``tests/conftest.py``) is kept.
    quiet_mjx_import: import ``mujoco.mjx`` now, without its MJX-Warp lines.
  """
  if matmul_precision is None:
    matmul_precision = default_matmul_precision()
  jax.config.update("jax_default_matmul_precision", matmul_precision)
  if jax_cache_dir:
    _enable_compilation_cache(jax_cache_dir)
  if quiet_mjx_import:
    import_mjx_quietly()
