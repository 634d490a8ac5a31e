"""Sweeps that resume: ``run.resume``, per-job run directories, the submitit launchers.

The unit tests of :mod:`mjx_musc.runs` run in-process; two tests run ``mjx-musc -m`` in
subprocesses on the tiny demo (2 scenarios × 2 keyframes, the shapes of test_cli.py, so
the persistent JAX cache serves their compiles): the basic launcher (run, resume, an
interrupted job, a changed command) and hydra-submitit-launcher's local executor; a third
checks the Slurm launcher's job script with a fake ``sbatch``.
"""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

from mjx_musc import runs
from mjx_musc.runners import comparison, demo, mae as mae_experiment, sweep
from mjx_musc.runners.registry import load_config, parse_config
from mjx_musc.schema import to_yaml
from cli_helpers import command as _command, env as _env  # tests/ is on sys.path

SWEEP = ["-m", "experiment=demo", "experiment.n_scenarios=2", "experiment.n_keyframes=2",
         "experiment.n_plot=1"]
TINY = ["experiment=demo", "experiment.n_scenarios=2", "experiment.n_keyframes=2"]


def _snapshot(path: pathlib.Path) -> dict[str, int]:
  """Every file under ``path`` (hidden ones too) with its modification time."""
  return {str(p.relative_to(path)): p.stat().st_mtime_ns for p in sorted(path.rglob("*"))
          if p.is_file()}


def _config_yaml(overrides) -> str:
  return to_yaml(parse_config(load_config(list(overrides))))


def _completed(path: pathlib.Path, config_yaml: str) -> pathlib.Path:
  with runs.RunDir.create(path, root=path.parent, experiment="demo") as run:
    run.write_metadata(config_yaml, 0, ["experiment=demo"])
    run.write_json("metrics.json", {"x": 1})
  return path


# ------------------------------------------------------------------------ runs.py logic


def test_completed_run_skips_only_the_same_run(tmp_path, capsys):
  path = _completed(tmp_path / "0", _config_yaml(TINY))
  before = _snapshot(path)
  # The same run, resumed from elsewhere (other run.* values): skipped.
  ours = _config_yaml(TINY + ["run.resume=true", "run.jax_cache_dir=null", "run.root=x"])
  assert runs.completed_run(path, ours, resume=True) == path
  assert capsys.readouterr().out == f"skipped: {path} is complete (run.resume=true)\n"
  assert runs.completed_run(path, ours, resume=True, verbose=False) == path
  assert capsys.readouterr().out == ""
  # Not resuming, no run.dir, or nothing complete there: the run goes ahead.
  assert runs.completed_run(path, ours, resume=False) is None
  assert runs.completed_run(None, ours, resume=True) is None
  assert runs.completed_run(tmp_path / "new", ours, resume=True) is None
  # A different run there: an error naming run.dir and the differing key.
  other = _config_yaml(TINY + ["experiment.seed=1", "run.resume=true"])
  with pytest.raises(runs.RunDirError, match=r"run\.dir: .*0 holds a different completed "
                     r"run .*experiment\.seed: 0 there, 1 here") as info:
    runs.completed_run(path, other, resume=True)
  assert "hydra.sweep.dir" in str(info.value)
  (path / runs.CONFIG).unlink()  # a completed run that cannot tell what it was
  with pytest.raises(runs.RunDirError, match="cannot be read"):
    runs.completed_run(path, ours, resume=True)
  assert set(_snapshot(path)) == set(before) - {runs.CONFIG}


def test_resume_reruns_partial_runs_only(tmp_path):
  done = _completed(tmp_path / "done", "a: 1\n")
  before = _snapshot(done)
  # Killed after config.yaml (no COMPLETE, no FAILED): refused unless resuming.
  killed = tmp_path / "killed"
  killed.mkdir()
  (killed / runs.CONFIG).write_text("a: 1\n")
  (killed / "recording.npz").write_bytes(b"half")
  with pytest.raises(runs.RunDirError, match=r"unfinished run .*run\.resume=true"):
    runs.prepare_run_dir(killed, root=tmp_path, experiment="demo")
  assert runs.prepare_run_dir(killed, root=tmp_path, experiment="demo", resume=True) == killed
  assert not any(killed.iterdir())
  # Killed while writing its first file: only our temporary is left.
  early = tmp_path / "early"
  early.mkdir()
  (early / ".config.yaml.abc123.tmp").write_text("a:")
  with runs.RunDir.create(early, root=tmp_path, experiment="demo", resume=True) as run:
    assert not any(early.iterdir())
    run.write_text(runs.CONFIG, "a: 2\n")
  assert runs.is_complete(early)
  # Failed (FAILED marker): rerun, as without resume.
  failed = tmp_path / "failed"
  failed.mkdir()
  (failed / runs.CONFIG).write_text("a: 1\n")
  (failed / runs.FAILED).write_text("boom\n")
  assert runs.prepare_run_dir(failed, root=tmp_path, experiment="demo", resume=True) == failed
  assert not any(failed.iterdir())
  # Never emptied, resume or not: a completed run and a directory that is not a run.
  with pytest.raises(runs.RunDirError, match=r"completed run .*run\.resume=true to skip"):
    runs.prepare_run_dir(done, root=tmp_path, experiment="demo", resume=True)
  foreign = tmp_path / "foreign"
  foreign.mkdir()
  (foreign / "thesis.tex").write_text("precious")
  with pytest.raises(runs.RunDirError, match="not an mjx_musc run"):
    runs.prepare_run_dir(foreign, root=tmp_path, experiment="demo", resume=True)
  assert (foreign / "thesis.tex").read_text() == "precious"
  assert _snapshot(done) == before


def test_sweep_jobs_lists_job_dirs_by_number(tmp_path):
  for num in (0, 2, 10):
    with runs.RunDir.create(tmp_path / str(num), root=tmp_path, experiment="demo") as run:
      run.write_metadata("a: 1\n", num, ["experiment=demo", f"experiment.seed={num}"])
  with pytest.raises(RuntimeError):
    with runs.RunDir.create(tmp_path / "1", root=tmp_path, experiment="demo") as run:
      run.write_metadata("a: 1\n", 1, ["experiment.seed=1"])
      raise RuntimeError("boom")
  (tmp_path / "3").mkdir()  # made by Hydra, the job not started yet: not a run
  (tmp_path / "4").mkdir()
  (tmp_path / "4" / runs.CONFIG).write_text("a: 1\n")  # running, or killed
  (tmp_path / ".submitit" / "123").mkdir(parents=True)
  (tmp_path / ".submitit" / "123" / runs.CONFIG).write_text("a: 1\n")
  (tmp_path / "multirun.yaml").write_text("hydra: {}\n")
  jobs = runs.sweep_jobs(tmp_path)
  assert [j.path.name for j in jobs] == ["0", "1", "2", "4", "10"]
  assert [(j.complete, j.failed) for j in jobs] == [(True, False), (False, True),
                                                    (True, False), (False, False),
                                                    (True, False)]
  assert jobs[2].overrides == ["experiment=demo", "experiment.seed=2"]
  assert jobs[3].overrides == []


@pytest.mark.parametrize("runner, module, patched, overrides", [
    ("run_demo", demo, "load_body", TINY),
    ("run_mae", mae_experiment, "load_body", ["experiment=mae"]),
    ("run_comparison", comparison, "load_setup", ["experiment=comparison"]),
    ("run_sweep", sweep, "load_setup", ["experiment=sweep"]),
])
def test_runners_skip_a_completed_run_before_any_work(runner, module, patched, overrides,
                                                      tmp_path, monkeypatch, capsys):
  path = _completed(tmp_path / "job", _config_yaml(overrides))
  before = _snapshot(path)

  def no_work(*args, **kwargs):
    raise AssertionError("a skipped run loads nothing")

  monkeypatch.setattr(module, patched, no_work)
  cfg = load_config(overrides + [f"run.dir={path}", "run.resume=true"])
  assert getattr(module, runner)(cfg) == path
  assert capsys.readouterr().out == f"skipped: {path} is complete (run.resume=true)\n"
  assert _snapshot(path) == before
  with pytest.raises(runs.RunDirError, match="different completed run"):
    getattr(module, runner)(load_config(overrides + [f"run.dir={path}", "run.resume=true",
                                                     "controller.stiffness=1e4"]))


# ---------------------------------------------------------------------- mjx-musc -m runs


def _mjx(args, cwd) -> subprocess.CompletedProcess:
  return subprocess.run(_command() + args, cwd=cwd, env=_env(), capture_output=True,
                        text=True, timeout=600)


def test_basic_sweep_resumes(tmp_path):
  sweep = tmp_path / "sweep"
  cmd = SWEEP + ["experiment.seed=0,1", f"hydra.sweep.dir={sweep}"]
  proc = _mjx(cmd, tmp_path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  jobs = runs.sweep_jobs(sweep)
  assert [(j.path, j.complete) for j in jobs] == [(sweep / "0", True), (sweep / "1", True)]
  assert [o for o in jobs[1].overrides if "seed" in o] == ["experiment.seed=1"]
  assert sorted(p.name for p in sweep.iterdir()) == ["0", "1", "multirun.yaml"]
  assert [p.name for p in tmp_path.iterdir()] == ["sweep"]  # no runs/, nothing of Hydra's

  # The same command, resumed: both jobs skipped, nothing rewritten.
  before = _snapshot(sweep)
  proc = _mjx(cmd + ["run.resume=true"], tmp_path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  for n in ("0", "1"):
    assert f"skipped: {sweep / n} is complete (run.resume=true)" in proc.stdout
  assert "[2/5] building" not in proc.stdout
  after = _snapshot(sweep)
  assert after.pop("multirun.yaml") and before.pop("multirun.yaml")  # Hydra rewrites it
  assert after == before

  # Job 1 interrupted (killed before COMPLETE, a leftover file): only job 1 reruns.
  (sweep / "1" / runs.COMPLETE).unlink()
  (sweep / "1" / "leftover.png").write_bytes(b"half")
  job0 = _snapshot(sweep / "0")
  proc = _mjx(cmd + ["run.resume=true"], tmp_path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert f"skipped: {sweep / '0'} is complete" in proc.stdout
  assert proc.stdout.count("[2/5] building") == 1 and f" s: {sweep / '1'}\n" in proc.stdout
  assert _snapshot(sweep / "0") == job0
  assert runs.is_complete(sweep / "1") and not (sweep / "1" / "leftover.png").exists()
  assert sorted(p.name for p in sweep.iterdir()) == ["0", "1", "multirun.yaml"]

  # A changed command into the same sweep: a clear error, nothing mixed or rewritten.
  before = _snapshot(sweep)
  proc = _mjx(SWEEP + ["experiment.seed=1,0", f"hydra.sweep.dir={sweep}", "run.resume=true"],
              tmp_path)
  assert proc.returncode == 2, proc.stdout + proc.stderr
  assert (f"run.dir: {sweep / '0'} holds a different completed run" in proc.stderr
          and "experiment.seed: 0 there, 1 here" in proc.stderr), proc.stderr
  assert "Traceback" not in proc.stderr
  after = _snapshot(sweep)
  after.pop("multirun.yaml"), before.pop("multirun.yaml")
  assert after == before


@pytest.mark.slow  # two sweeps through submitit's local executor, four subprocess jobs (~50 s on 2 cores); the basic launcher's resume test stays in the default run
def test_submitit_local_sweep_resumes(tmp_path):
  pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
  sweep = tmp_path / "sweep"
  cmd = SWEEP + ["hydra/launcher=local", "experiment.seed=0,1", f"hydra.sweep.dir={sweep}"]
  proc = _mjx(cmd, tmp_path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  jobs = runs.sweep_jobs(sweep)
  assert [(j.path, j.complete) for j in jobs] == [(sweep / "0", True), (sweep / "1", True)]
  assert (sweep / "multirun.yaml").is_file() and (sweep / ".submitit").is_dir()
  assert [p.name for p in tmp_path.iterdir()] == ["sweep"]
  logs = lambda: "".join(p.read_text() for p in (sweep / ".submitit").rglob("*_log.out"))
  assert logs().count("[5/5] plotting 1 scenario(s)") == 2

  before = {k: v for k, v in _snapshot(sweep).items() if k[0] in "01"}
  proc = _mjx(cmd + ["run.resume=true"], tmp_path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert {k: v for k, v in _snapshot(sweep).items() if k[0] in "01"} == before
  for n in ("0", "1"):  # the jobs' output goes to submitit's logs
    assert f"skipped: {sweep / n} is complete (run.resume=true)" in logs()


def test_slurm_launcher_writes_the_sbatch_script(tmp_path):
  """``hydra/launcher=slurm`` composes and submits one job array (a fake ``sbatch``)."""
  pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
  bin_dir = tmp_path / "bin"
  bin_dir.mkdir()
  script = tmp_path / "submitted.sh"
  (bin_dir / "sbatch").write_text(f'#!/bin/sh\ncat "$1" > {script}\nexit 1\n')
  (bin_dir / "srun").write_text("#!/bin/sh\nexit 0\n")
  for f in bin_dir.iterdir():
    f.chmod(0o755)
  env = _env()
  env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
  sweep = tmp_path / "sweep"
  proc = subprocess.run(_command() + SWEEP + [
      "hydra/launcher=slurm", "hydra.launcher.partition=gpu", "experiment.seed=0,1,2",
      f"hydra.sweep.dir={sweep}"], cwd=tmp_path, env=env, capture_output=True, text=True,
      timeout=300)
  assert proc.returncode != 0 and "FailedJobError" in proc.stderr  # our sbatch refused
  text = script.read_text()
  for line in ["#SBATCH --array=0-2%3", "#SBATCH --partition=gpu", "#SBATCH --gpus-per-node=1",
               "#SBATCH --cpus-per-task=8", "#SBATCH --mem=64GB", "#SBATCH --time=240",
               "#SBATCH --job-name=mjx-musc", "export JAX_PLATFORMS=cuda",
               f"#SBATCH --output={sweep}/.submitit/%A_%a/%A_%a_0_log.out"]:
    assert line in text.splitlines(), line
  assert runs.sweep_jobs(sweep) == []  # nothing ran
