"""The shrunken comparison protocol of the tests, defined once in
``notebooks/make_small_results.py`` (whose runs the notebook tests read): 4 teachings of a
4 s motion (20 keyframes), rollouts in chunks of 5, one push per teaching. Every run on
these shapes compiles the same rollout programs, so the persistent cache serves them all.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.util
import os
import pathlib
from collections.abc import Iterator, Sequence
from types import ModuleType

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def small_results_script() -> ModuleType:
  """``notebooks/make_small_results.py`` as a module."""
  spec = importlib.util.spec_from_file_location("make_small_results",
                                                ROOT / "notebooks" / "make_small_results.py")
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


_SCRIPT = small_results_script()
START: str = _SCRIPT.START
#: The comparison protocol, shrunken; no persistent cache of its own (the suite's serves).
SMALL: list[str] = (["run.jax_cache_dir=null", "experiment.n_teachings=4"] + _SCRIPT.MOTION
                    + ["experiment.video.enabled=false"])  # the shared small run renders one
#: A tiny MAE: seconds to train, poor on purpose.
TINY_MAE: list[str] = list(_SCRIPT.TINY_MAE)


@contextlib.contextmanager
def _session_lock(path: pathlib.Path) -> Iterator[None]:
  path.parent.mkdir(parents=True, exist_ok=True)
  with open(path, "w") as f:
    fcntl.flock(f, fcntl.LOCK_EX)  # released when the file closes
    yield


def shared_small_results(tmp_path_factory: pytest.TempPathFactory,
                         only: Sequence[str] | None = None) -> dict[str, pathlib.Path]:
  """``make_small_results``' runs, made once per test session for every xdist worker.

  test_comparison.py's trained-MAE run and the notebooks' comparison are the same run:
  the first file that needs it makes it (under a lock, in its process), the other finds
  it complete (``run.resume=true``). The directory is the session's shared temporary
  directory (the workers' base temporary directories sit in it).
  """
  base = tmp_path_factory.getbasetemp()
  shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
  out = shared / "shared_small_results"
  with _session_lock(shared / "shared_small_results.lock"):
    return _SCRIPT.make_small_results(out, in_process=True, quiet=True, only=only)
