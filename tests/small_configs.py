"""The shrunken comparison protocol of the tests, defined once in
``notebooks/make_small_results.py`` (whose runs the notebook tests read): 4 teachings of a
4 s motion (20 keyframes), rollouts in chunks of 5, one push per teaching. Every run on
these shapes compiles the same rollout programs, so the persistent cache serves them all.
"""

from __future__ import annotations

import importlib.util
import pathlib
from types import ModuleType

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
SMALL: list[str] = ["run.jax_cache_dir=null", "experiment.n_teachings=4"] + _SCRIPT.MOTION
#: A tiny MAE: seconds to train, poor on purpose.
TINY_MAE: list[str] = list(_SCRIPT.TINY_MAE)
