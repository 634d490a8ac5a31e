"""The demo run and the ``mjx-musc`` command line: smoke runs on a shrunken config.

Every real rollout here has the same shape (2 scenarios × 2 keyframes), so the JAX
compilations are shared through the persistent cache (``.jax_cache``, see conftest);
only two subprocesses run.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np
import pytest

from mjx_musc import cli, runs
from mjx_musc.runners import demo
from mjx_musc.sim import human
from mjx_musc.runners.registry import load_config, load_run_config
from mjx_musc.errors import NonFiniteRolloutError
from mjx_musc.sim.simulate import Recording, Scenario
from cli_helpers import command as _command, env as _env  # tests/ is on sys.path

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMALL = ["experiment=demo", "experiment.n_scenarios=2", "experiment.n_keyframes=2", "experiment.n_plot=2"]
FIGURES = ["joint_angles", "tensions", "delta_l_e", "external_force", "hand_path"]


def _completes(path: pathlib.Path) -> list[pathlib.Path]:
  return sorted(path.rglob(runs.COMPLETE))


def _check_run_dir(path: pathlib.Path, n_scenarios: int = 2, n_keyframes: int = 2) -> None:
  for name in ["config.yaml", "versions.json", "seed", "recording.npz", "scenarios.npz",
               "metrics.json", "summary.csv", runs.COMPLETE] + [f"{f}.png" for f in FIGURES]:
    assert (path / name).is_file(), name
  assert not (path / runs.FAILED).exists()
  assert not [p for p in path.iterdir() if p.name.endswith(".tmp")]
  with np.load(path / "recording.npz", allow_pickle=False) as f:
    assert set(Recording.__dataclass_fields__) <= set(f.files)
    assert f["theta"].shape[:2] == (n_scenarios, n_keyframes)
    assert np.isfinite(f["tension"]).all()
  rec = demo.load_recording(path)
  assert rec.tension.shape[:2] == (n_scenarios, n_keyframes)
  versions = json.loads((path / "versions.json").read_text())
  assert versions["jax"] == jax.__version__ and versions["mujoco"] and versions["device"]
  metrics = json.loads((path / "metrics.json").read_text())
  assert len(metrics["scenarios"]) == n_scenarios
  assert metrics["physics_steps_per_s"] > 0
  assert all(r["max_tension_n"] > 0 for r in metrics["scenarios"])
  assert len((path / "summary.csv").read_text().splitlines()) == n_scenarios + 1
  for f in FIGURES:
    assert (path / f"{f}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  cfg = load_run_config(path)
  assert cfg.experiment.n_scenarios == n_scenarios
  assert (path / "seed").read_text().strip() == str(cfg.experiment.seed)


def test_demo_smoke_in_process(tmp_path, capsys):
  cfg = load_config(SMALL + [f"run.dir={tmp_path / 'run'}", "run.jax_cache_dir=null"])
  path = demo.run_demo(cfg)
  assert path == tmp_path / "run"
  _check_run_dir(path)
  out = capsys.readouterr().out
  for stage in ["[1/5] loading", "[2/5] building", "[3/5] running the batched rollout (C "
                "MuJoCo)", "c rollouts", "[4/5] saving",
                "[5/5] plotting", "steps/s", "max f N", "done in"]:
    assert stage in out, stage
  # The completed run is never overwritten; it fails before touching anything.
  before = {p.name: p.read_bytes() for p in path.iterdir()}
  with pytest.raises(runs.RunDirError, match="holds a completed run"):
    demo.run_demo(cfg, verbose=False)
  assert {p.name: p.read_bytes() for p in path.iterdir()} == before


def _fake_scenarios(body, params, spec, exp, *, backend="mjx") -> Scenario:
  b, t, n = exp.n_scenarios, spec.n_keyframes, body.n_muscles
  batch = lambda tree: jax.tree.map(lambda x: np.broadcast_to(np.asarray(x), (b,) + np.shape(x)),
                                    tree)
  return Scenario(qpos0=np.tile(body.mj_model.qpos0, (b, 1)), l0=np.zeros((b, n)),
                  commands=np.zeros((b, t, n)), push=batch(human.no_push()),
                  hand=batch(human.no_hand(t)), key=np.zeros((b, 2), np.uint32),
                  delta_l_e0=np.zeros((b, n)))


def _nan_rollout(body, params, scen, spec, **_):
  b, t = np.shape(scen.qpos0)[0], spec.n_keyframes
  n, nj, ns = body.n_muscles, len(body.spec.joint_names), len(body.spec.record_site_ids)
  z = lambda *s: np.zeros((b, t) + s, np.float32)
  rec = Recording(l=z(n), f=z(n), tension=z(n), delta_l_e=z(n), theta=z(nj), qvel=z(nj),
                  tendon_length=z(n), site_pos=z(ns, 3), contact_force=z(0),
                  external_force=z(3))
  rec.theta[1, -1, 2] = np.nan
  return rec, {"compile_s": 0.0, "run_s": 1.0}


def test_nan_fails_clearly_and_leaves_earlier_runs_untouched(tmp_path, monkeypatch, capsys):
  root = tmp_path / "runs"
  earlier = root / "demo" / "20000101-000000"
  earlier.mkdir(parents=True)
  (earlier / "metrics.json").write_text("{}")
  (earlier / runs.COMPLETE).write_text("done\n")
  before = {p.name: p.read_bytes() for p in earlier.iterdir()}
  monkeypatch.setattr(demo, "build_scenarios", _fake_scenarios)
  monkeypatch.setattr(demo, "simulate_batch", _nan_rollout)
  cfg = load_config(SMALL + [f"run.root={root}", "run.jax_cache_dir=null"])
  with pytest.raises(NonFiniteRolloutError, match=r"\[1\] in signals \['theta'\]") as info:
    demo.run_demo(cfg)
  assert info.value.scenarios == [1]
  assert "[4/5] saving recording and metrics ... failed" in capsys.readouterr().out
  new = [p for p in (root / "demo").iterdir() if p != earlier]
  assert len(new) == 1 and any("FAILED" in n for n in info.value.__notes__)
  assert not runs.is_complete(new[0])
  assert "[1]" in (new[0] / runs.FAILED).read_text()
  assert (new[0] / "recording.npz").is_file()  # kept for inspection
  assert {p.name: p.read_bytes() for p in earlier.iterdir()} == before


@pytest.mark.parametrize("override, field, status", [
    ("experiment.n_scenarios=0", "experiment.n_scenarios", 2),
    ("experiment.n_scenarioz=3", "experiment.n_scenarioz", 2),
    ("body.muscles=[bicepz]", "body.muscles", 2),
    ("body.mjcf=no_such_model.xml", "body.mjcf", 2),
    ("experiment.n_keyframes=abc", "experiment.n_keyframes", 2),
    ("body=arm_boxx", "body=arm_boxx: no such option; did you mean 'arm_box'", 2),
])
def test_cli_bad_overrides_in_process(override, field, status, tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  # Hydra must not install logging handlers on pytest's capture streams.
  monkeypatch.setattr(sys, "argv", ["mjx-musc", "experiment=demo", override,
                                    "run.jax_cache_dir=null", "hydra/job_logging=none",
                                    "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == status
  err = capsys.readouterr().err
  assert field in err and "Traceback" not in err
  assert len(err.strip().splitlines()) == 1  # one line naming the key
  assert not _completes(tmp_path)
  if status == 2 and override.startswith("body."):
    assert "did you mean biceps" in err or "file not found" in err


def test_cli_subprocess_runs_the_demo(tmp_path):
  cmd = _command() + SMALL + ["experiment.n_plot=1", "run.root=out"]
  proc = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True,
                        timeout=600)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "[5/5] plotting 1 scenario(s)" in proc.stdout and "Traceback" not in proc.stderr
  assert proc.stdout.startswith("mjx-musc demo: 2 scenarios")  # no MJX-Warp import lines
  [complete] = _completes(tmp_path)
  path = complete.parent
  assert path.parent == tmp_path / "out" / "demo"
  _check_run_dir(path)
  assert os.listdir(tmp_path) == ["out"]  # Hydra left nothing in the working directory
  overrides = (path / "overrides.yaml").read_text()
  assert "experiment.n_keyframes=2" in overrides


def test_cli_subprocess_rejects_unknown_key(tmp_path):
  proc = subprocess.run(_command() + ["experiment=demo", "experiment.n_scenarioz=3"],
                        cwd=tmp_path, env=_env(),
                        capture_output=True, text=True, timeout=300)
  assert proc.returncode != 0
  assert "experiment.n_scenarioz: unknown key; did you mean 'n_scenarios'" in proc.stderr
  assert "Traceback" not in proc.stderr + proc.stdout
  assert not list(tmp_path.iterdir())


def test_experiment_script_runs_the_demo_through_the_library(tmp_path):
  """``experiments/demo.py``: the registry's config, the demo's runner, the CLI's endings."""
  script = [sys.executable, str(ROOT / "experiments" / "demo.py")]
  run_dir = tmp_path / "run"
  proc = subprocess.run(script + SMALL[1:] + ["experiment.n_plot=1", f"run.dir={run_dir}"],
                        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=600)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert proc.stdout.startswith("mjx-musc demo: 2 scenarios") and "[5/5] plotting" in proc.stdout
  _check_run_dir(run_dir)
  bad = subprocess.run(script + ["experiment.n_scenarioz=3"], cwd=tmp_path, env=_env(),
                       capture_output=True, text=True, timeout=300)
  assert bad.returncode == 2
  assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]
  assert "experiment.n_scenarioz: unknown key; did you mean 'n_scenarios'" in bad.stderr
