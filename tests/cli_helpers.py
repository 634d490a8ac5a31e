"""Running the ``mjx-musc`` command in a subprocess from the tests."""

from __future__ import annotations

import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
JAX_CACHE = pathlib.Path(os.environ.get("MJX_MUSC_TEST_JAX_CACHE", ROOT / ".jax_cache"))


def env() -> dict[str, str]:
  env = dict(os.environ)
  env.update(MJX_MUSC_JAX_CACHE=str(JAX_CACHE), MPLBACKEND="Agg",
             JAX_PLATFORMS="cpu", HYDRA_FULL_ERROR="0")
  env.pop("HYDRA_FULL_ERROR")
  return env


def command() -> list[str]:
  script = pathlib.Path(sys.executable).parent / "mjx-musc"
  return [str(script)] if script.is_file() else [sys.executable, "-m", "mjx_musc.cli"]


