"""Helpers shared by the benchmark scripts (machine description, versions, OOM test)."""

from __future__ import annotations

import importlib.metadata
import json
import pathlib
import platform
from typing import Any

import numpy as np

#: Distributions whose versions every benchmark records.
PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax", "numpy")


def version(dist: str) -> str:
  """Installed version of a distribution, or ``"not installed"``."""
  try:
    return importlib.metadata.version(dist)
  except importlib.metadata.PackageNotFoundError:
    return "not installed"


def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
  """``{distribution: version}`` plus ``python``."""
  out = {name: version(name) for name in packages}
  out["python"] = platform.python_version()
  return out


def cpu_name() -> str:
  """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
  try:
    for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
      if line.startswith("model name"):
        return line.split(":", 1)[1].strip()
  except OSError:
    pass
  return platform.processor() or platform.machine()


def is_oom(err: BaseException) -> bool:
  """Whether an exception is an out-of-memory error (host or accelerator)."""
  text = f"{type(err).__name__}: {err}".lower()
  return isinstance(err, MemoryError) or any(
      s in text for s in ("resource_exhausted", "out of memory", "oom", "cannot allocate"))


def write_results(path: str | pathlib.Path, results: dict[str, Any]) -> pathlib.Path:
  """Write a benchmark's results as JSON (arrays as lists) and say where."""
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text(json.dumps(results, indent=2, default=lambda o: np.asarray(o).tolist()))
  print(f"results written to {path}")
  return path
