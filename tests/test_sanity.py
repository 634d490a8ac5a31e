"""The physics sanity report (mjx_musc.report.sanity) and the runs it stops."""

from __future__ import annotations

import json
import re
import sys

import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc import cli, runs
from mjx_musc.report import sanity
from mjx_musc.sim import body as body_lib
from test_body import DEFAULTS_MJCF  # tests/ is on sys.path

LIMIT = np.full(3, 600.0)


def _targets(s: int = 40, seed: int = 0) -> np.ndarray:
  return np.random.default_rng(seed).uniform(-1.0, 1.0, (s, 2))


def test_a_healthy_body_passes():
  tg = _targets()
  th = tg + np.deg2rad(0.5) * np.random.default_rng(1).standard_normal(tg.shape)
  f = np.random.default_rng(2).uniform(20.0, 300.0, (40, 3))
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=th, theta_target=tg)
  assert r["failures"] == [] and r["warnings"] == []
  assert r["samples"] == 40 and r["at_limit_fraction"] == 0.0 and r["slack_fraction"] == 0.0
  assert 0.3 < r["posture_error_mean_deg"] < 1.0 and r["following_r2"] > 0.99
  assert sanity.format_sanity(r).endswith("— ok")
  json.dumps(r)  # metrics.json-ready


@pytest.mark.parametrize("tension, match", [
    (np.full((40, 3), 600.0), r"100% of the tensions sit at the motor limit"),
    (np.zeros((40, 3)), r"100% of the tensions are below 1 N: the muscles produce no force"),
])
def test_meaningless_tensions_fail(tension, match):
  r = sanity.physics_sanity(tension, LIMIT, what="original motion")
  assert len(r["failures"]) == 1
  assert any(pytest.approx(1.0) == r[k] for k in ("at_limit_fraction", "slack_fraction"))
  with pytest.raises(mm.PhysicsSanityError, match=rf"original motion: {match}.*my.xml"):
    sanity.check_sanity([r], "my.xml")


def test_an_arm_that_does_not_follow_fails_and_one_that_lags_warns():
  tg = _targets()
  hanging = np.zeros_like(tg) + np.array([-1.2, 0.3])  # gravity wins wherever it points
  f = np.full((40, 3), 100.0)
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=hanging, theta_target=tg)
  assert r["following_r2"] < 0 and r["posture_error_mean_deg"] > 20
  assert "off its targets on average" in r["failures"][0]
  small = 0.1 * tg  # ±6°: an arm stuck 15° away from them follows none of it
  stuck = np.zeros_like(small) + np.deg2rad([12.0, 9.0])
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=stuck, theta_target=small)
  assert r["following_r2"] < 0 and 10 < r["posture_error_mean_deg"] < 20
  assert "does not follow its commands: R²" in r["failures"][0]
  # 6° off everywhere but following: a warning, not a failure.
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=tg + np.deg2rad(6.0) / np.sqrt(2),
                            theta_target=tg)
  assert r["failures"] == [] and "mean posture error 6.0°" in r["warnings"][0]
  # Constant targets have no spread: no R², no verdict on following.
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=hanging, theta_target=tg[:1])
  assert np.isnan(r["following_r2"])
  # Close targets under pushes: low R² at small errors is no failure.
  near = tg[:1] + 1e-3 * tg
  r = sanity.physics_sanity(f, LIMIT, what="x", theta=near + np.deg2rad(2.0), theta_target=near)
  assert r["following_r2"] < 0 and r["failures"] == []


def test_one_pinned_muscle_fails_and_push_samples_are_not_judged():
  f = np.full((40, 3), 100.0)
  f[:30, 1] = 600.0  # 75 % of one muscle's samples, 25 % of all tensions
  r = sanity.physics_sanity(f, LIMIT, what="x", muscle_names=["a", "b", "c"])
  assert r["at_limit_fraction"] == 0.25 and r["muscle_at_limit_max"] == "b"
  assert r["failures"] == ["muscle b sits at the motor limit in 75% of the samples (> 50%)"]
  # A push's deflection: judged only where no push acts.
  tg = _targets()
  th = tg.copy()
  th[:30] += 1.0  # 57° off while pushed
  quiet = np.arange(40) >= 30
  r = sanity.physics_sanity(np.full((40, 3), 100.0), LIMIT, what="x", theta=th,
                            theta_target=tg, posture_samples=quiet)
  assert r["posture_samples"] == 10 and r["posture_error_max_deg"] == 0.0
  assert r["failures"] == [] and r["warnings"] == []


def test_a_sweep_stops_only_when_every_point_fails():
  ok = sanity.physics_sanity(np.full((8, 3), 100.0), LIMIT, what="original motion")
  bad = sanity.physics_sanity(np.zeros((8, 3)), LIMIT, what="original motion")
  said, saved = [], []
  metrics: dict = {}
  sanity.record_point_sanity([[ok], [bad], [ok]], metrics=metrics, say=said.append, mjcf="m",
                             save=saved.append)
  assert not saved and metrics["physics_check"] == [ok]
  assert [d["point"] for d in metrics["physics_check_points"]] == [1]
  assert "1 failed" in said[0] and said[1].startswith("      WARNING: point 1: original motion")
  with pytest.raises(mm.PhysicsSanityError, match=r"every sweep point fails"):
    sanity.record_point_sanity([[bad], [bad]], metrics={}, say=said.append, mjcf="m",
                               save=saved.append)
  assert len(saved) == 1
  sanity.record_point_sanity([[bad], [bad]], metrics={}, say=said.append, mjcf="m",
                             save=saved.append, fail=False)
  assert "every point failed the physics check; going on" in said[-1]


def test_thresholds_and_nonfinite_samples():
  f = np.full((100, 1), 100.0)
  f[:10] = 600.0  # 10 % at the limit: a warning
  f[10:70] = 0.0  # 60 % slack: a warning
  f[70] = np.nan  # left out (the runner's NaN check names it)
  r = sanity.physics_sanity(f, 600.0, what="x")
  assert r["samples"] == 99 and r["failures"] == [] and len(r["warnings"]) == 2
  assert r["at_limit_fraction"] == pytest.approx(10 / 99)


def test_the_silent_wrong_physics_ends_the_run(tmp_path, monkeypatch, capsys):
  """A user's case: a <default> muscle class inherited by the installed actuators (the old
  loader set gain and bias only). Their ctrl moves an activation, nothing pulls; the demo
  completed (reported: 43–123° joint errors, tensions pinned at 600 N). Now it ends with
  exit 3, FAILED, no table."""
  old_fields = {k: body_lib.MUSCLE_ACTUATOR_FIELDS[k]
                for k in ("gaintype", "gainprm", "biastype", "ctrllimited", "forcelimited")}
  monkeypatch.setattr(body_lib, "MUSCLE_ACTUATOR_FIELDS", old_fields)
  monkeypatch.setattr(body_lib, "check_muscle_actuators", lambda *a: None)
  p = tmp_path / "defaults.xml"
  p.write_text(DEFAULTS_MJCF)
  monkeypatch.chdir(tmp_path)
  # Through the command line, in process (Hydra must not log to pytest's capture streams).
  monkeypatch.setattr(sys, "argv", [
      "mjx-musc", "experiment=demo", "experiment.n_scenarios=4", "experiment.n_keyframes=10",
      "experiment.n_plot=0", "experiment.max_force=10.0", f"body.mjcf={p}",
      "body.force_site=tip", "body.record_sites=[tip]", "run.dir=run",
      "run.jax_cache_dir=null", "hydra/job_logging=none", "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == 3
  captured = capsys.readouterr()
  # Measured (2026-12-17): muscle 'front' pinned in 60 % of the samples, 36° mean error.
  assert re.search(r"mjx-musc: physics check failed: the simulated body does not behave "
                   r"\(held postures: muscle front sits at the motor limit in \d+% of the "
                   r"samples \(> 50%\), the arm is [\d.]+° off its targets on average", captured.err)
  assert "marked FAILED" in captured.err and "Traceback" not in captured.err
  assert "physics check (held postures" in captured.out and "FAILED" in captured.out
  run = tmp_path / "run"
  assert (run / runs.FAILED).is_file() and not runs.is_complete(run)
  assert not (run / "summary.csv").exists()  # never a table
  report = json.loads((run / "metrics.json").read_text())["physics_check"][0]
  assert report["failures"] and report["what"] == "held postures"
  # run.physics_check=warn goes on (same shapes: no new compile) and keeps the verdict.
  monkeypatch.setattr(sys, "argv", sys.argv[:-3] + ["run.dir=warned", "run.physics_check=warn"]
                      + sys.argv[-2:])
  cli.main()
  out = capsys.readouterr().out
  assert "WARNING: the physics check failed (held postures: " in out and "max f N" in out
  assert runs.is_complete(tmp_path / "warned")
  kept = json.loads((tmp_path / "warned" / "metrics.json").read_text())["physics_check"]
  assert kept[0]["failures"] == report["failures"]


def test_bad_physics_check_setting(tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  monkeypatch.setattr(sys, "argv", ["mjx-musc", "experiment=demo", "run.physics_check=maybe",
                                    "hydra/job_logging=none", "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == 2
  err = capsys.readouterr().err
  assert "run.physics_check must be 'fail' or 'warn', got 'maybe'" in err
  assert not list(tmp_path.rglob(runs.COMPLETE))
