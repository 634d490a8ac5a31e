"""Shared fixtures: one loaded body, default params, and a persistent JAX compile cache."""

from __future__ import annotations

import gc
import os
import pathlib

import jax

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Persistent compilation cache inside the checkout: reruns of the suite skip XLA compiles.
# MJX_MUSC_TEST_JAX_CACHE points it elsewhere (e.g. an empty directory, to time a cold CI run).
JAX_CACHE = pathlib.Path(os.environ.get("MJX_MUSC_TEST_JAX_CACHE", ROOT / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", str(JAX_CACHE))
# Every program, the eager ops' small ones too: the per-file drop of executables below made
# a cold run compile 4 636 programs under 0.5 s (179 s of the two workers' time, 2026-12-22),
# 41 % of them again in a later file; from the persistent cache they load in milliseconds.
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

import mjx_musc as mm  # noqa: E402
from mjx_musc import runtime  # noqa: E402

# The process-wide settings every entry point sets (full-precision matmuls, the quiet
# mujoco.mjx import; docs/design.md §6.5): tests of library functions run as the CLI does.
runtime.configure()


# Seconds per file of a cold run on 2 cores (compiles, mostly), roughly. With
# `--dist loadfile` each file runs on one worker, so the heavy files go out first (longest
# processing time first) and the light ones fill in at the end; otherwise a heavy file
# handed out last becomes the critical path. Unlisted files: cheap, last.
# An order that hands out a file reusing another's programs after it (test_comparison and
# test_tasks first, test_teaching etc. later) measured slower cold on 2 cores (pytest
# 1 008 s against 863 s, 2026-12-18), so costliest-first stays.
FILE_COST = {"test_simulate.py": 400, "test_comparison.py": 300, "test_body.py": 260,
             "test_sweep.py": 230, "test_datasets.py": 220, "test_benchmarks.py": 190,
             "test_teaching.py": 160, "test_sharding.py": 150, "test_multirun.py": 150,
             "test_reference.py": 110, "test_mae.py": 100, "test_mae_experiment.py": 80,
             "test_cli.py": 75, "test_tasks.py": 240, "test_ik.py": 40,
             "test_notebooks.py": 150, "test_analysis.py": 30,
             "test_oracle.py": 200, "test_demonstrations.py": 150, "test_byo_mjcf.py": 150,
             "test_sanity.py": 120, "test_static_state.py": 250}


def pytest_configure(config):
  if hasattr(config.option, "loadscopereorder"):  # xdist: keep our file order (below)
    config.option.loadscopereorder = False


def pytest_collection_modifyitems(session, config, items):
  items.sort(key=lambda item: -FILE_COST.get(item.path.name, 0))  # stable within a file


@pytest.fixture(autouse=True, scope="module")
def _fresh_executables_per_file():
  """Drop this process's compiled programs after each test file (the persistent cache
  still serves them). A worker otherwise accumulates every file's executables (8 GB
  after eight heavy files), and jaxlib 0.10.2 on CPU then segfaulted serializing a new
  executable into the cache, reproducibly after one such sequence of files and never
  in a fresh process."""
  yield
  _drop_executables()
  gc.collect()


def _drop_executables() -> None:
  """``jax.clear_caches()`` except the traced programs (``pjit._infer_params_cached``).

  The executables go (what grew the worker), the jaxprs stay: tracing a program again
  in each file cost more than lowering it and loading it from the persistent cache
  (CTRL ≈ 3.5 s, an MJX rollout ≈ 5.7 s, the exact EST ≈ 8 s to trace on 2 cores; a
  warm run of four files 129 → 115 s). JAX internals: where they are not as in jax
  0.10, everything is cleared."""
  try:
    from jax._src import pjit, util
    from jax._src.lib import _jax
    keep, caches = pjit._infer_params_cached, list(util._caches)
  except (ImportError, AttributeError):
    jax.clear_caches()
    return
  for cache in caches:
    if cache is not keep:
      cache.cache_clear()
  pjit._cpp_pjit_cache_fun_only.clear()
  pjit._cpp_pjit_cache_explicit_attributes.clear()
  _jax.PjitFunctionCache.clear_all()


@pytest.fixture(scope="session")
def body() -> mm.Body:
  return mm.load_body()


@pytest.fixture(scope="session")
def exact_params(body) -> mm.SimParams:
  """Parameters with every realism knob off (exact tests)."""
  return mm.sim_params(body, realism=mm.RealismConfig(enabled=False))


@pytest.fixture(scope="session")
def default_params(body) -> mm.SimParams:
  """Parameters with the documented realism defaults."""
  return mm.sim_params(body)


@pytest.fixture(scope="session")
def data0(body):
  return mm.initial_data(body)


if os.environ.get("MJX_MUSC_TEST_COMPILE_LOG"):
  # Measuring aid: MJX_MUSC_TEST_COMPILE_LOG=<dir> appends every XLA compile (test id,
  # program, seconds) to <dir>/<worker>.tsv, to see which tests compile what, and every
  # persistent-cache hit and miss (test id, hit|miss, program, key) to <worker>.keys.tsv,
  # to see which files share a program, and every trace of a program taking ≥ 0.05 s
  # (test id, program, seconds) to <worker>.trace.tsv.
  import logging
  import re

  _LOG = pathlib.Path(os.environ["MJX_MUSC_TEST_COMPILE_LOG"])
  _LOG.mkdir(parents=True, exist_ok=True)
  _current = ["(collect)"]

  class _CompileLog(logging.Handler):
    def emit(self, record):
      msg = record.getMessage()
      name = os.environ.get("PYTEST_XDIST_WORKER", "main")
      m = re.match(r"Finished XLA compilation of (.*) in ([0-9.e-]+) sec", msg)
      if m:
        with open(_LOG / f"{name}.tsv", "a") as f:
          f.write(f"{_current[0]}\t{m.group(1)}\t{m.group(2)}\n")
      # Which programs share a persistent-cache entry across files (<worker>.keys.tsv):
      # test id, hit or miss, program, cache key.
      m = re.match(r"(Persistent compilation cache hit|PERSISTENT COMPILATION CACHE MISS) "
                   r"for '(.*)' with key '(.*)'", msg)
      if m:
        with open(_LOG / f"{name}.keys.tsv", "a") as f:
          kind = "hit" if m.group(1).endswith("hit") else "miss"
          f.write(f"{_current[0]}\t{kind}\t{m.group(2)}\t{m.group(3)}\n")

  def _trace_log(event: str, duration: float, **kw) -> None:
    # Tracing is paid in every process whatever the persistent cache holds.
    if event == "/jax/core/compile/jaxpr_trace_duration" and duration >= 0.05:
      name = os.environ.get("PYTEST_XDIST_WORKER", "main")
      with open(_LOG / f"{name}.trace.tsv", "a") as f:
        f.write(f"{_current[0]}\t{kw.get('fun_name')}\t{duration:.3f}\n")

  jax.monitoring.register_event_duration_secs_listener(_trace_log)
  jax.config.update("jax_log_compiles", True)
  logging.getLogger("jax").addHandler(_CompileLog())
  logging.getLogger("jax._src.compiler").setLevel(logging.DEBUG)  # cache misses and keys

  @pytest.hookimpl(wrapper=True)
  def pytest_runtest_protocol(item, nextitem):
    _current[0] = item.nodeid
    return (yield)
