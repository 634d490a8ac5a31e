"""Shared fixtures: one loaded body, default params, and a persistent JAX compile cache."""

from __future__ import annotations

import os
import pathlib

import jax

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Persistent compilation cache inside the checkout: reruns of the suite skip XLA compiles.
jax.config.update("jax_compilation_cache_dir", str(ROOT / ".jax_cache"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

import mjx_musc as mm  # noqa: E402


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
