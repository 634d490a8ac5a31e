"""Smoke tests of the benchmark scripts on tiny configurations (no timing asserts)."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import pathlib
import subprocess
import sys
from collections.abc import Iterator
from types import ModuleType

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
  # 3 scenarios × 2 keyframes: test_simulate's random-push rollout program (one compile).
  out = bench.main(["--batches", "3", "--keyframes", "2", "--cpu-batches", "2",
                    "--cpu-threads", "1", "--repeats", "1", "--json", str(path)])
  printed = capsys.readouterr().out
  assert "jax.devices()" in printed and "best MJX / C baseline" in printed
  saved = json.loads(path.read_text())
  assert saved["meta"]["physics_steps"] == 200  # 2 keyframes of 25 ticks × 4 steps
  rows = saved["results"]
  threads = list(dict.fromkeys([os.cpu_count() or 1, 1]))  # all cores, then 1
  assert [(r["impl"], r["batch"], r["threads"]) for r in rows] == (
      [("mjx", 3, None)] + [("c", 2, t) for t in threads])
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


@pytest.mark.slow  # an end-to-end benchmark run (~45 s on 2 cores)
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


# ------------------------------------------------- benchmarks/ablation.py, benchmarks/memory.py
# Tiny sizes: a 0.4 s motion (2 keyframes), 2 teachings, 2 methods, chunks of 6 rollouts. The
# memory test compiles its whole-horizon program at the same shapes (T = 2, B = 6), so it
# reuses the ablation's compile (in-process, or from the persistent cache).

ABLATION_SCRIPT = SCRIPT.parent / "ablation.py"
MEMORY_SCRIPT = SCRIPT.parent / "memory.py"
STAGES = {"original", "teaching", "compensation", "reproduction"}


def _load_script(path: pathlib.Path, name: str) -> ModuleType:
  spec = importlib.util.spec_from_file_location(name, path)
  module = importlib.util.module_from_spec(spec)
  sys.modules[spec.name] = module  # dataclasses look their module up there
  spec.loader.exec_module(module)
  return module


@pytest.fixture
def script_module(request: pytest.FixtureRequest) -> Iterator[ModuleType]:
  path, name = request.param
  try:
    yield _load_script(path, name)
  finally:
    sys.modules.pop(name, None)


@pytest.mark.parametrize("path, flags", [
    (ABLATION_SCRIPT, ("--teachings", "--batch", "--c-teachings", "--duration", "--checkpoint",
                       "--random-mae", "--json")),
    (MEMORY_SCRIPT, ("--horizons", "--batches", "--time-chunk", "--keep", "--measure",
                     "--json"))])
def test_new_benchmarks_help(path: pathlib.Path, flags: tuple[str, ...]) -> None:
  out = subprocess.run([sys.executable, str(path), "--help"], capture_output=True, text=True,
                       timeout=120, check=True)
  for flag in flags:
    assert flag in out.stdout


def _finite_positive(x: object) -> bool:
  return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


@pytest.mark.slow  # an end-to-end benchmark run (~30-110 s on 2 cores); the tiniest rollout and tension-solve runs stay in the default run
@pytest.mark.parametrize("script_module", [(ABLATION_SCRIPT, "bench_ablation")], indirect=True)
def test_ablation_tiny_run(script_module: ModuleType, tmp_path: pathlib.Path, capsys) -> None:
  path = tmp_path / "bench" / "ablation.json"
  out = script_module.main(["--teachings", "2", "--c-teachings", "1", "--duration", "0.4",
                            "--methods", "ALL", "NONE", "--batch", "8", "--quiet",
                            "--json", str(path)])
  printed = capsys.readouterr().out
  assert "jax.devices()" in printed and "MJX after compilation" in printed
  assert "ablation: 2 teachings × 2 methods × 2 limiter settings" in printed
  saved = json.loads(path.read_text())
  assert saved["summary"] == out["summary"]
  cfg = saved["config"]
  assert (cfg["teachings"], cfg["methods"], cfg["limiter"]) == (2, ["ALL", "NONE"], [False, True])
  assert (cfg["n_keyframes"], cfg["physics_steps_per_rollout"]) == (2, 200)
  assert cfg["rollouts"] == 2 * (1 + 2 * (1 + 2)) and cfg["chunk"] == 6  # L·(N+1) < --batch
  for call in ("first", "second"):
    r = saved["mjx"][call]
    assert set(r["seconds"]) == STAGES and all(v >= 0 for v in r["seconds"].values())
    for k in ("total_s", "physics_steps_per_s", "teachings_methods_limiter_per_s"):
      assert _finite_positive(r[k]), (call, k, r[k])
    assert r["nonfinite_teachings"] == {"count": 0, "per_limiter": [0, 0], "of": 4}
  assert saved["mjx"]["compile_s_first_minus_second"] >= 0
  assert saved["mjx"]["max_abs_E_difference_first_second_deg"] == 0.0  # same inputs, same E
  assert len(saved["rollout_calls"]) == 2  # teaching, reproduction
  probe = saved["compile_probe"]["programs"]
  assert len(probe) == 2 and "compile_s" in probe[0] and probe[0]["compile_s"] >= 0
  assert _finite_positive(probe[0]["device_bytes"])
  assert saved["c_rows_source"] == "recorded MJX rollout rows" and saved["c_teachings"] == 1
  assert [r["threads"] for r in saved["c"]] == [os.cpu_count() or 1]
  for r in saved["c"]:
    assert r["rollouts"] == 2 * (1 + 1) + 2 * 1 * 2 and r["nonfinite_rollouts"] == 0
    for k in ("wall_s", "physics_steps_per_s", "teachings_methods_limiter_per_s"):
      assert _finite_positive(r[k]), (k, r[k])
  assert _finite_positive(saved["ratio_mjx_to_c"])
  goals = saved["goals"]
  assert goals["paper_scale"] is False and goals["seconds_goal_met"] is None
  assert isinstance(goals["steps_goal_met"], bool) and isinstance(goals["ratio_goal_met"], bool)
  meta = saved["meta"]
  assert {"jax", "jaxlib", "mujoco", "mujoco-mjx"} <= set(meta["versions"])
  assert meta["cpu_count"] == os.cpu_count() and "--teachings" in meta["argv"]
  with pytest.raises(SystemExit):
    script_module.parse_args(["--teachings", "0"])
  with pytest.raises(SystemExit):
    script_module.parse_args(["--checkpoint", "x", "--random-mae"])


@pytest.mark.slow  # an end-to-end benchmark run (~30-110 s on 2 cores); the tiniest rollout and tension-solve runs stay in the default run
@pytest.mark.parametrize("script_module", [(MEMORY_SCRIPT, "bench_memory")], indirect=True)
def test_memory_tiny_run(script_module: ModuleType, tmp_path: pathlib.Path, capsys) -> None:
  path = tmp_path / "memory.json"
  out = script_module.main(["--horizons", "2", "--batches", "6", "--time-chunk", "1",
                            "--json", str(path)])
  printed = capsys.readouterr().out
  assert "whole / segmented total memory" in printed
  saved = json.loads(path.read_text())
  rows = saved["results"]
  assert [(r["T"], r["B"], r["program"], r["keyframes"], r["calls"]) for r in rows] == [
      (2, 6, "whole", 2, 1), (2, 6, "segment", 1, 2)]
  for r in rows:
    assert r["status"] == "ok", r
    assert r["total_bytes"] == (r["argument_bytes"] + r["output_bytes"] + r["temp_bytes"]
                                - r["alias_bytes"])
    assert _finite_positive(r["total_bytes"]) and r["compile_s"] >= 0
  assert saved["max_T"] == 2 and _finite_positive(saved["ratio_whole_to_segment_at_max_T"]["6"])
  assert saved["ratio_whole_to_segment_at_max_T"] == out["ratio_whole_to_segment_at_max_T"]
  assert saved["measured"] is None  # CPU: no device memory stats, no measurement by default
  with pytest.raises(SystemExit):
    script_module.parse_args(["--time-chunk", "0"])
