"""The shared run lifecycle, the registry of experiment kinds and the process-wide settings
(:mod:`mjx_musc.runners.lifecycle`, :mod:`mjx_musc.runners.registry`,
:mod:`mjx_musc.runtime`); no rollout runs here."""

from __future__ import annotations

import ast
import dataclasses
import io
import os
import pathlib
import subprocess
import sys

import pytest

from mjx_musc.errors import ConfigError
from mjx_musc.runners import comparison, demo, lifecycle, mae, registry, sweep, tasks
from mjx_musc.sim import rollouts
from mjx_musc.runners.registry import load_config

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_every_kind_is_registered_once_with_its_schema():
  assert list(registry.EXPERIMENTS) == ["demo", "mae", "comparison", "sweep",
                                        "learn_compensation", "wiping",
                                        "drawing"]
  for kind, entry in registry.EXPERIMENTS.items():
    assert entry.kind == kind
    assert kind in lifecycle.schema_kinds(entry.schema)  # the schema's Literal accepts it
  with pytest.raises(ConfigError, match=r"^experiment\.kind: must be one of .*did you mean "
                     r"'sweep'"):
    registry.experiment_kind({"experiment": {"kind": "swep"}})
  assert registry.experiment_kind({}) == "comparison"


def test_a_runner_rejects_another_kind_naming_the_key():
  with pytest.raises(ConfigError, match=r"^experiment\.kind: ComparisonRunConfig is the config "
                     r"of experiment\.kind=comparison, got 'sweep'"):
    comparison.run_comparison(load_config(["experiment=sweep"]), verbose=False)
  with pytest.raises(ConfigError, match=r"experiment\.kind: DemoConfig .* got 'mae'"):
    demo.run_demo({"experiment": {"kind": "mae"}}, verbose=False)
  # no kind: the runner's own schema (not the main job's)
  cfg = lifecycle.parse_run_config({"experiment": {"n_scenarios": 3}}, demo.DemoConfig,
                                   demo.validate_demo)
  assert isinstance(cfg, demo.DemoConfig) and cfg.experiment.n_scenarios == 3


def test_stage_lists_follow_the_config():
  train = list(mae.TRAIN_STAGES)
  cmp = load_config(["run.jax_cache_dir=null"])
  assert comparison.comparison_stages(cmp) == ["load", *train, "teach", "table", "plot",
                                                "video"]
  exact = load_config(["experiment.body_model=exact", "experiment.oracle.enabled=true",
                       "experiment.demonstrations.enabled=true"])
  assert comparison.comparison_stages(exact) == ["load", "teach", "table", "plot", "video",
                                                 "oracle", "demos"]
  quiet = load_config(["experiment.body_model=exact", "experiment.video.enabled=false"])
  assert comparison.comparison_stages(quiet) == ["load", "teach", "table", "plot"]
  # a sweep has neither an ORACLE nor a demonstrations stage, whatever those keys say
  sw = load_config(["experiment=sweep", "experiment.oracle.enabled=true"])
  assert sweep.sweep_stages(sw) == ["load", *train, "teach", "table", "plot"]
  assert tasks.task_stages(load_config(["experiment=drawing"]))[-1] == "video"
  no_online = load_config(["experiment=mae", "experiment.online.enabled=false"])
  assert mae.mae_stages(no_online) == ["load", *train, "ctrl"]
  assert demo.demo_stages(load_config(["experiment=demo"])) == ["load", "scenarios", "rollout",
                                                                "save", "plot"]


def test_progress_counts_the_declared_stages_and_catches_a_stale_list():
  out = io.StringIO()
  progress = lifecycle.Progress(["load", "plot"], stream=out)
  with progress.stage("load", "loading") as st:
    st.note = "ok"
  progress.say("a line")
  assert out.getvalue().startswith("[1/2] loading ... ") and "(ok)" in out.getvalue()
  with pytest.raises(RuntimeError, match=r"stage 'table' entered where the stage list "
                     r"\['load', 'plot'\] has 'plot' next"):
    with progress.stage("table", "tables"):
      pass
  with progress.stage("plot", "figures"):
    pass
  assert set(progress.seconds) == {"load", "plot"}
  with pytest.raises(RuntimeError, match="has None next"):
    with progress.stage("extra", "one too many"):
      pass


def test_start_run_prints_the_banner_and_opens_the_run_dir(tmp_path, capsys):
  cfg = load_config(["experiment=demo", f"run.dir={tmp_path / 'run'}", "run.jax_cache_dir=null"])
  started = lifecycle.start_run(cfg, schema=demo.DemoConfig, validate=demo.validate_demo,
                                stages=demo.demo_stages, banner=lambda c, where: f"hi {where}")
  assert isinstance(started, lifecycle.StartedRun) and started.progress.total == 5
  assert started.backend in ("mjx", "c")
  with pytest.raises(RuntimeError, match="boom"):
    with started.run_dir() as run:
      assert (run.path / "config.yaml").is_file() and (run.path / "seed").is_file()
      raise RuntimeError("boom")
  assert (tmp_path / "run" / "FAILED").is_file()
  out = capsys.readouterr().out
  law = ""
  if started.backend == "c":  # which muscle law the C rollouts step, and why NumPy if so
    name, why = rollouts.c_law()
    law = " (muscle law compiled)" if name == "compiled" else f" (muscle law in NumPy: {why})"
  assert out.splitlines() == [f"hi {started.platform} ({started.device}), {started.backend} "
                              f"rollouts{law}", f"      run directory: {tmp_path / 'run'}"]


def test_the_configs_live_beside_their_runners():
  for entry in registry.EXPERIMENTS.values():
    module = entry.schema.__module__
    assert module.startswith("mjx_musc.runners."), module
    assert entry.run.__module__ == module, (entry.run, module)
  from mjx_musc.protocol import tasks as task_protocol
  from mjx_musc.report import render

  hints = {f.name: f.type for f in dataclasses.fields(tasks.TaskExperimentConfig)}
  for key, module in (("path", task_protocol), ("ik", task_protocol), ("guide", task_protocol),
                      ("variation", task_protocol), ("video", render)):
    assert hasattr(module, hints[key]), (key, module)


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
  return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                        env={**os.environ, "JAX_PLATFORMS": "cpu", **env}, timeout=300)


def test_importing_the_package_changes_no_process_wide_setting():
  proc = _python("import sys, jax\n"
                 "before = jax.config.jax_default_matmul_precision\n"
                 "import mjx_musc, mjx_musc.cli, mjx_musc.runtime\n"
                 "assert 'mujoco.mjx' not in sys.modules, 'imported eagerly'\n"
                 "assert jax.config.jax_default_matmul_precision == before, 'precision'\n"
                 "mjx_musc.runtime.configure()\n"
                 "print(jax.config.jax_default_matmul_precision)\n"
                 "print(mjx_musc.load_body.__module__)\n")
  assert proc.returncode == 0, proc.stderr
  # TF32 (JAX's default on NVIDIA GPUs) broke CTRL and the MAE's length differences.
  assert proc.stdout.splitlines() == ["highest", "mjx_musc.sim.body"]  # no MJX-Warp lines
  proc = _python("import jax, mjx_musc.runtime as r; r.configure(); "
                 "print(jax.config.jax_default_matmul_precision)",
                 MJX_MUSC_MATMUL_PRECISION="default")
  assert proc.stdout.strip() == "default", proc.stderr


def test_entry_points_configure_the_process():
  """Every benchmark's ``main`` and the CLI's entry functions call
  ``runtime.configure`` (the benchmarks import the library directly)."""
  def calls_configure(fn: ast.FunctionDef) -> bool:
    return any(isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
               and n.func.attr == "configure" for n in ast.walk(fn))

  for path in [*sorted((ROOT / "benchmarks").glob("*.py")), ROOT / "mjx_musc" / "cli.py"]:
    tree = ast.parse(path.read_text())
    if path.name == "gpu_suite.py":
      # The GPU suite only orchestrates: its stages are the CLI and the benchmarks above,
      # each in its own process (which configures itself); it never imports the library.
      assert not any(isinstance(n, (ast.Import, ast.ImportFrom)) and "mjx_musc" in (
          getattr(n, "module", None) or " ".join(a.name for a in n.names))
          for n in ast.walk(tree)), path
      continue
    mains = [n for n in tree.body if isinstance(n, ast.FunctionDef)
             and n.name in ("main", "_app", "collect_main")]
    assert all(calls_configure(fn) for fn in mains), path
    if path.name not in ("common.py",):
      assert mains, path
  from mjx_musc import runtime  # the compilation cache has one switch
  assert "_enable_compilation_cache" in vars(runtime)
  callers = [p for p in (ROOT / "mjx_musc").rglob("*.py")
             if "_enable_compilation_cache(" in p.read_text()]
  assert callers == [ROOT / "mjx_musc" / "runtime.py"]


@pytest.mark.parametrize("script, option", [
    ("demo", "demo"), ("mae", "mae"), ("comparison", "comparison"), ("sweep", "sweep"),
    ("tasks", "wiping")])
def test_experiment_scripts_build_the_config_through_the_registry(script, option):
  text = (ROOT / "experiments" / f"{script}.py").read_text()
  assert "runtime.configure()" in text and "load_config(" in text
  assert f'"experiment={option}"' in text
  assert len(text.splitlines()) < 80  # short: the work is in the library
