"""Smoke tests of benchmarks/rollout.py on its tiniest configuration (no timing asserts)."""

from __future__ import annotations

import importlib.util
import json
import os
import pathlib
import subprocess
import sys

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "rollout.py"


@pytest.fixture(scope="module")
def bench():
  spec = importlib.util.spec_from_file_location("bench_rollout", SCRIPT)
  module = importlib.util.module_from_spec(spec)
  sys.modules[spec.name] = module  # dataclasses look their module up there
  try:
    spec.loader.exec_module(module)
    yield module
  finally:
    sys.modules.pop(spec.name, None)


def test_help_runs_by_subprocess():
  out = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True,
                       text=True, timeout=120, check=True)
  for flag in ("--batches", "--keyframes", "--cpu-threads", "--json"):
    assert flag in out.stdout


def test_tiniest_run_writes_json(bench, tmp_path, capsys):
  path = tmp_path / "bench" / "rollout.json"
  out = bench.main(["--batches", "2", "--keyframes", "1", "--cpu-batches", "2",
                    "--cpu-threads", "1", "--repeats", "1", "--json", str(path)])
  printed = capsys.readouterr().out
  assert "jax.devices()" in printed and "best MJX / C baseline" in printed
  saved = json.loads(path.read_text())
  assert saved["meta"]["physics_steps"] == 100  # 1 keyframe = 25 ticks × 4 steps
  rows = saved["results"]
  threads = list(dict.fromkeys([os.cpu_count() or 1, 1]))  # all cores, then 1
  assert [(r["impl"], r["batch"], r["threads"]) for r in rows] == (
      [("mjx", 2, None)] + [("c", 2, t) for t in threads])
  for r in rows:
    assert r["status"] == "ok", r
    assert r["steps_per_s"] > 0 and r["wall_s"] > 0
  assert rows[0]["compile_s"] > 0 and rows[0]["nonfinite"] == 0
  assert saved["ratio_best_mjx_to_c"] == pytest.approx(out["ratio_best_mjx_to_c"])
  assert saved["ratio_best_mjx_to_c"] > 0


def test_bad_arguments_exit(bench):
  with pytest.raises(SystemExit):
    bench.parse_args(["--batches", "0"])


SOLVE_SCRIPT = SCRIPT.parent / "tension_solve.py"


def test_tension_solve_tiniest_run(tmp_path, capsys):
  spec = importlib.util.spec_from_file_location("bench_tension_solve", SOLVE_SCRIPT)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  path = tmp_path / "solve.json"
  out = module.main(["--hidden", "16", "--iterations", "20", "--calls", "3", "--batches", "2",
                     "--repeats", "1", "--json", str(path)])
  printed = capsys.readouterr().out
  assert "CPU single MAE solve" in printed and "solves/s" in printed
  saved = json.loads(path.read_text())
  assert [(r["model"], r["calls"]) for r in saved["single"]] == [("mae", 3), ("exact", 3)]
  assert all(r["median_ms"] > 0 for r in saved["single"])
  assert saved["batched"][0]["batch"] == 2 and saved["batched"][0]["solves_per_s"] > 0
  assert saved["cpu_single_median_ms"] == pytest.approx(out["cpu_single_median_ms"])
  with pytest.raises(SystemExit):
    module.parse_args(["--calls", "0"])
