"""benchmarks/gpu_suite.py: one real ``--small`` run on the CPU, then its checks redone on
doctored inputs (``--recheck``, nothing rerun). No timing is asserted.

The small run is three subprocesses (the main job with a tiny MAE, the ablation benchmark
on its checkpoint, the rollout benchmark); they share the tests' persistent compilation
cache (``.jax_cache``), so a rerun mostly traces and loads.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
from types import ModuleType

import pytest

from cli_helpers import JAX_CACHE, env as _env  # tests/ is on sys.path

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "gpu_suite.py"
SUMMARY_KEYS = {"suite", "card", "platform", "stages", "peak_gpu_bytes", "main", "ablation",
                "rollout", "goals", "checks", "headline", "failed_checks", "failed_stages",
                "passed", "exit_code", "files"}
REFERENCE_CHECKS = ("original_motion", "est", "e_orderings")


@pytest.fixture(scope="module")
def suite() -> ModuleType:
  spec = importlib.util.spec_from_file_location("bench_gpu_suite", SCRIPT)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, int, str]:
  """The suite's ``--small`` run: ``(out, exit status, printed output)``."""
  out = tmp_path_factory.mktemp("gpu_suite") / "small"
  proc = subprocess.run([sys.executable, str(SCRIPT), "--small", "--out", str(out),
                         "--compile-cache", str(JAX_CACHE)], env=_env(), cwd=ROOT,
                        capture_output=True, text=True, timeout=2400)
  return out, proc.returncode, proc.stdout + proc.stderr


def _positive(x: object) -> bool:
  return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def _copy(src: pathlib.Path, dst: pathlib.Path) -> pathlib.Path:
  shutil.copytree(src, dst)
  return dst


@pytest.mark.slow  # the real --small suite: three compiling subprocesses (~4 min cold)
def test_small_run_summary(small_run: tuple[pathlib.Path, int, str]) -> None:
  out, rc, printed = small_run
  assert rc == 0, printed[-4000:]
  assert "=== gpu_suite summary ===" in printed
  s = json.loads((out / "summary.json").read_text())
  assert SUMMARY_KEYS <= set(s), set(s) ^ SUMMARY_KEYS
  assert s["suite"]["mode"] == "small" and s["passed"] and s["exit_code"] == 0
  for name in ("main", "ablation", "rollout"):
    stage = s["stages"][name]
    assert stage["status"] == "ok" and stage["exit_code"] == 0, stage
    assert (out / stage["log"]).is_file()
    assert stage["wall_s"] > 0 and stage["budget_s"] > 0
  # The CPU backend reports no memory stats: null, not a made-up number.
  assert s["platform"] == "cpu"
  assert s["peak_gpu_bytes"] == {"main": None, "ablation": None, "rollout": None}
  for name in ("main", "ablation", "rollout"):
    mem = json.loads((out / "stages" / f"{name}_memory.json").read_text())
    assert mem["exit"] == 0 and mem["peak_bytes_in_use"] is None
  # Steps/s: positive finite numbers, from the stages' own JSON.
  roll, abl = s["rollout"], s["ablation"]
  assert _positive(roll["best_mjx_steps_per_s"]) and _positive(roll["best_c_steps_per_s"])
  assert _positive(roll["ratio_mjx_to_c"])
  assert all(_positive(r["steps_per_s"]) for r in roll["rows"])
  assert {r["impl"] for r in roll["rows"]} == {"mjx", "c"}
  assert _positive(abl["steady_s"]) and _positive(abl["steady_physics_steps_per_s"])
  assert _positive(abl["c_physics_steps_per_s"]) and _positive(abl["ratio_mjx_to_c"])
  head = s["headline"]
  assert set(head) >= {"rollout_steps_per_s", "ratio_vs_c_all_cores", "ablation_steady_s",
                       "card", "date"}
  assert head["rollout_steps_per_s"] == roll["best_mjx_steps_per_s"]
  assert head["ablation_steady_s"] == abl["steady_s"]
  assert all(g["met"] is None for g in s["goals"].values())  # small: no goal applies
  # The finiteness check ran (every stage reported its count) and passed.
  fin = s["checks"]["finite"]
  assert fin["status"] == "passed", fin
  assert len(fin["components"]) == 5 and not any(fin["components"].values())
  for name in REFERENCE_CHECKS:
    assert s["checks"][name]["status"] == "not applicable (small)"
  # The main job's compact files, the figure, the tables.
  for name in ("metrics.json", "E_table.csv", "E_table.md", "config.yaml"):
    assert (out / "main" / name).is_file(), name
  assert not list((out / "main").glob("*.npz"))  # the large arrays stay in the work dir
  assert s["files"]["figure"] == "rollout_steps_per_s.png"
  assert (out / "rollout_steps_per_s.png").stat().st_size > 1000
  tables = (out / "tables.md").read_text()
  assert "## Validity checks" in tables and "## Rollout throughput" in tables
  assert not pathlib.Path(s["suite"]["work_dir"]).exists()  # the temporary work dir is gone


@pytest.mark.slow  # the real --small suite: three compiling subprocesses (~4 min cold)
def test_recheck_against_itself_passes(suite: ModuleType, small_run, tmp_path: pathlib.Path
                                       ) -> None:
  out = _copy(small_run[0], tmp_path / "run")
  ref = tmp_path / "ref"
  ref.mkdir()
  for name in ("metrics.json", "E_table.csv"):
    shutil.copy(out / "main" / name, ref / name)
  # The tiny MAE is far from the 0.35° bound; the bound is lifted here, not the comparisons.
  rc = suite.main(["--recheck", str(out), "--reference-checks", "on", "--cpu-reference",
                   str(ref), "--max-est-deg", "1e3"])
  s = json.loads((out / "summary.json").read_text())
  assert rc == 0 and s["exit_code"] == 0
  assert {k: c["status"] for k, c in s["checks"].items()} == dict.fromkeys(
      ("finite",) + REFERENCE_CHECKS, "passed")
  assert s["checks"]["original_motion"]["difference_deg"] == 0.0
  per = s["checks"]["e_orderings"]["per_limiter"]
  assert set(per) == {"off", "on"} and all(p["reversed"] == 0 for p in per.values())
  assert s["suite"]["rechecked_with"][:1] == ["--recheck"]


@pytest.mark.slow  # the real --small suite: three compiling subprocesses (~4 min cold)
def test_doctored_reference_fails(suite: ModuleType, small_run, tmp_path: pathlib.Path,
                                  capsys: pytest.CaptureFixture) -> None:
  out = _copy(small_run[0], tmp_path / "run")
  ref = tmp_path / "ref"
  ref.mkdir()
  metrics = json.loads((out / "main" / "metrics.json").read_text())
  for rep in metrics["physics_check"]:
    if rep["what"] == "original motion":
      rep["posture_error_mean_deg"] += 1.0  # 1° apart: beyond the 0.3° tolerance
  (ref / "metrics.json").write_text(json.dumps(metrics))
  rows = (out / "main" / "E_table.csv").read_text().splitlines()
  header = rows[0].split(",")
  col, lim = header.index("rank"), header.index("limiter")
  cells = [r.split(",") for r in rows[1:]]
  n_off = sum(c[lim] == "off" for c in cells)
  for c in cells:  # the reference ranks the limiter-off methods the other way round
    if c[lim] == "off":
      c[col] = str(n_off + 1 - int(c[col]))
  (ref / "E_table.csv").write_text("\n".join([rows[0]] + [",".join(c) for c in cells]) + "\n")
  rc = suite.main(["--recheck", str(out), "--reference-checks", "on", "--cpu-reference",
                   str(ref), "--max-est-deg", "1e3"])
  printed = capsys.readouterr().out
  s = json.loads((out / "summary.json").read_text())
  assert rc == 1 and s["exit_code"] == 1 and not s["passed"]
  assert set(s["failed_checks"]) == {"original_motion", "e_orderings"}
  assert s["checks"]["original_motion"]["difference_deg"] == pytest.approx(1.0)
  assert s["checks"]["e_orderings"]["reversed"]
  assert s["checks"]["e_orderings"]["per_limiter"]["on"]["reversed"] == 0
  assert "check original_motion  FAILED" in printed and "exit status 1" in printed
  # The default EST bound (0.35°) fails the tiny MAE too.
  rc = suite.main(["--recheck", str(out), "--reference-checks", "on", "--cpu-reference",
                   str(ref)])
  assert rc == 1 and "est" in json.loads((out / "summary.json").read_text())["failed_checks"]


@pytest.mark.slow  # the real --small suite: three compiling subprocesses (~4 min cold)
def test_nonfinite_teaching_fails(suite: ModuleType, small_run, tmp_path: pathlib.Path) -> None:
  out = _copy(small_run[0], tmp_path / "run")
  path = out / "stages" / "ablation.json"
  abl = json.loads(path.read_text())
  abl["mjx"]["second"]["nonfinite_teachings"]["count"] = 1
  path.write_text(json.dumps(abl))
  rc = suite.main(["--recheck", str(out)])
  s = json.loads((out / "summary.json").read_text())
  assert rc == 1 and s["failed_checks"] == ["finite"]
  assert s["checks"]["finite"]["components"]["ablation: second call's teachings"] == 1
  assert s["checks"]["est"]["status"] == "not applicable (small)"  # still a small run


@pytest.mark.slow  # the real --small suite: three compiling subprocesses (~4 min cold)
def test_record(suite: ModuleType, small_run, tmp_path: pathlib.Path) -> None:
  out = _copy(small_run[0], tmp_path / "run")
  record = tmp_path / "gpu_suite.json"
  # --record is refused for a small run, by the parser and on a recheck ...
  with pytest.raises(SystemExit):
    suite.parse_args(["--small", "--record"])
  assert suite.main(["--recheck", str(out), "--record", "--record-path", str(record)]) == 2
  assert not record.exists()
  # ... and writes the headline for a real one (here a small run relabelled "full").
  s = json.loads((out / "summary.json").read_text())
  s["suite"]["mode"] = "full"
  (out / "summary.json").write_text(json.dumps(s))
  rc = suite.main(["--recheck", str(out), "--reference-checks", "off", "--record",
                   "--record-path", str(record), "--archive", str(tmp_path / "suite.tgz")])
  assert rc == 0
  import tarfile
  with tarfile.open(tmp_path / "suite.tgz") as tar:  # one file for a few-files machine
    names = tar.getnames()
  assert "run/summary.json" in names and "gpu_suite.json" in names
  rec = json.loads(record.read_text())
  for key in ("rollout_steps_per_s", "ratio_vs_c_all_cores", "ablation_steady_s", "card",
              "date"):
    assert rec[key] is not None, key
  assert rec["rollout_steps_per_s"] == s["headline"]["rollout_steps_per_s"]
  assert rec["peak_gpu_bytes"] == {"main": None, "ablation": None, "rollout": None}


def test_bad_arguments(suite: ModuleType, tmp_path: pathlib.Path) -> None:
  with pytest.raises(SystemExit):
    suite.parse_args(["--budget", "nonsense", "10"])
  with pytest.raises(SystemExit):
    suite.parse_args(["--recheck", str(tmp_path)])  # no summary.json there


def test_a_stage_is_done_when_its_output_is(suite: ModuleType, tmp_path: pathlib.Path) -> None:
  """A stage whose done marker appears counts as done: its outputs are taken at once and a
  process that does not exit is stopped with status ok; a marker left from before is no
  sign of completion; one that exits by itself reports its exit status."""
  out = tmp_path / "out"
  for sub in ("logs", "stages"):
    (out / sub).mkdir(parents=True)
  env = dict(os.environ, PYTHONUNBUFFERED="1")
  marker = tmp_path / "COMPLETE"

  def script(name: str, body: str) -> str:
    path = tmp_path / name
    path.write_text(f"import pathlib, time\nmarker = pathlib.Path({str(marker)!r})\n{body}\n")
    return str(path)

  taken = []
  rec = suite.run_stage("main", [script("linger.py", "marker.write_text('x')\ntime.sleep(600)")],
                        120.0, out, env, done_marker=marker,
                        on_done=lambda: taken.append(marker.read_text()), grace=1.0)
  assert rec["status"] == "ok" and "was stopped" in rec["note"], rec
  assert taken == ["x"] and rec["done_s"] <= rec["wall_s"]  # stopped by the grace path, not the budget
  mem = json.loads((out / "stages" / "main_memory.json").read_text())
  assert mem["exit"] == "terminated"
  # The marker exists already (an earlier run's): not done, so out of its budget.
  rec = suite.run_stage("ablation", [script("sleep.py", "time.sleep(600)")], 5.0, out, env,
                        done_marker=marker, grace=1.0)
  assert rec["status"].startswith("ran out of its budget") and "note" not in rec, rec
  rec = suite.run_stage("rollout", [script("quick.py", "marker.write_text('y')")], 120.0, out,
                        env, done_marker=marker, grace=60.0)
  assert rec["status"] == "ok" and rec["exit_code"] == 0 and "note" not in rec, rec
  assert json.loads((out / "stages" / "rollout_memory.json").read_text())["exit"] == 0
