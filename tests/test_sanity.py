"""The physics sanity report (mjx_musc.report.sanity) and the runs it stops."""

from __future__ import annotations

import json
import re
import sys
import types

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
  assert len(r["failures"]) == 1
  assert r["failures"][0].startswith("muscle b sits at the motor limit in 75% of the samples "
                                     "(> 50%): set body.unit.motor_tension_limit=")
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


def test_tendon_path_check_names_the_jumps():
  """Recorded path lengths against C's at the same postures: agreement at float32
  resolution passes; a wrap flip (+80 mm at one keyframe of one muscle, as MJX 3.17's own
  wrap did) is counted, named and warned about; NaN samples are left out."""
  names = ("a", "b", "c")
  Lc = np.random.default_rng(0).uniform(0.1, 0.3, (2, 4, 6, 3))
  L = (Lc + 1e-6).astype(np.float32)
  f = np.full(Lc.shape, 50.0)
  ok = sanity.physics_sanity(f, LIMIT, what="teachings", muscle_names=names,
                             path_length=L, path_length_c=Lc)
  assert ok["path_jumps"] == 0 and ok["warnings"] == [] and ok["path_jump_max_mm"] < 1e-2
  L[1, 2, 5, 1] += 0.08
  L[0, 3, 0, 2] = np.nan
  r = sanity.physics_sanity(f, LIMIT, what="teachings", muscle_names=names,
                            path_length=L, path_length_c=Lc)
  assert r["path_jumps"] == 1 and r["failures"] == []
  assert r["path_jumps_worst"] == [{"rollout": [1, 2], "keyframe": 5, "muscle": "b",
                                    "recorded_mm": pytest.approx(Lc[1, 2, 5, 1] * 1e3 + 80, abs=1e-3),
                                    "c_mm": pytest.approx(Lc[1, 2, 5, 1] * 1e3)}]
  assert "b at keyframe 5 of rollout (1, 2)" in r["warnings"][0]
  assert "1 path-length jumps" in sanity.format_sanity(r)
  json.dumps(r)


def test_path_lengths_oracle_is_c_mujoco():
  """:func:`mjx_musc.sim.reference.path_lengths` is ``mj_fwdPosition``'s ``ten_length``."""
  import mujoco

  from mjx_musc.sim import reference
  body = mm.load_body(mm.BodyConfig())
  theta = np.deg2rad([[10.0, 20.0, 5.0, 60.0, -10.0], [np.nan, 0, 0, 0, 0]])
  L = reference.path_lengths(body, theta)
  m, d = body.mj_model, mujoco.MjData(body.mj_model)
  d.qpos[np.asarray(body.spec.qpos_adr)] = theta[0]
  mujoco.mj_fwdPosition(m, d)
  np.testing.assert_allclose(L[0], d.ten_length[np.asarray(body.spec.tendon_ids)], atol=1e-12)
  assert np.isnan(L[1]).all()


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
                   r"samples \(> 50%\): set body.unit.motor_tension_limit=\d+ or more .*?, "
                   r"the arm is [\d.]+° off its targets on average", captured.err)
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


def _pinned_b(samples: int = 40, pinned: int = 8) -> np.ndarray:
  """Tensions of muscles a, b, c with b at the 600 N limit in the first ``pinned`` samples
  (8 of 40: 6.7 % of all tensions, a warning; 20 % of b's, no failure)."""
  f = np.full((samples, 3), 100.0)
  f[:pinned, 1] = 600.0
  return f


def test_the_motor_limit_warning_names_the_key_and_a_value_from_f_ref():
  """The user's case: tensions pinned at 600 N where the commands asked for more. The
  suggestion is the largest per-muscle 99th percentile of f_ref / 0.98, rounded up to a
  readable step (50 N between 500 and 1 000 N)."""
  names = ["a", "b", "c"]
  f_ref = np.full((100, 3), 150.0)
  f_ref[:, 1] = 300.0
  f_ref[95:, 1] = 784.0  # 5 % of the keyframes: the 99th percentile, 784 / 0.98 = 800
  r = sanity.physics_sanity(_pinned_b(), LIMIT, what="original motion", muscle_names=names,
                            needed_tension=f_ref)
  assert r["failures"] == [] and len(r["warnings"]) == 1
  assert r["suggested_motor_tension_limit_n"] == 800.0 and r["suggested_from"] == "needed"
  assert r["needed_tension_p99_n"] == pytest.approx(784.0)
  w = r["warnings"][0]
  assert w.startswith("6.7% of the tensions at the motor limit: set "
                      "body.unit.motor_tension_limit=800 or more: the commands ask muscle b "
                      "for 784 N") and "\n" not in w
  # A function is called only where the message needs it (the demo recomputes f_ref).
  calls = []
  lazy = lambda: calls.append(1) or f_ref
  sanity.physics_sanity(np.full((40, 3), 100.0), LIMIT, what="x", needed_tension=lazy)
  assert calls == []
  assert sanity.physics_sanity(_pinned_b(), LIMIT, what="x",
                               needed_tension=lazy)["suggested_motor_tension_limit_n"] == 800.0
  assert calls == [1]
  # Unknown f_ref: 1.5 × the measured 99th percentile (clipped at 600 N), said to be a
  # lower bound; an f_ref below the limit says the commands are not what pins them.
  for needed, why in [(None, "what the commands asked for is not known here"),
                      (np.full((100, 3), 300.0), "the commands ask for at most 300 N")]:
    r = sanity.physics_sanity(_pinned_b(), LIMIT, what="teachings", needed_tension=needed)
    assert r["suggested_motor_tension_limit_n"] == 900.0 and r["suggested_from"] == "measured"
    assert "body.unit.motor_tension_limit=900 or more" in r["warnings"][0]
    assert "bounds the need only from below" in r["warnings"][0] and why in r["warnings"][0]
  # A failure names it too; readable steps.
  r = sanity.physics_sanity(np.full((40, 3), 600.0), LIMIT, what="x", needed_tension=f_ref)
  assert "body.unit.motor_tension_limit=800 or more" in r["failures"][0]
  assert [sanity.readable_ceil(x) for x in (3.3, 87.0, 612.0, 1041.0)] == [3.4, 90, 650, 1100]
  json.dumps(r)


def test_the_posture_warning_names_the_worst_joint_and_keyframe():
  """6° off in the shoulder everywhere (the worst joint on average) and the elbow 30° off
  at keyframe 21 of rollout 1 (the worst sample); its neighbours at 20 and 22 are the same
  episode and not listed again."""
  joints = ["shoulder", "elbow", "wrist"]
  tg = np.random.default_rng(0).uniform(-1.0, 1.0, (2, 30, 3))
  th = tg.copy()
  th[..., 0] += np.deg2rad(6.0)
  th[1, 20:23, 1] += np.deg2rad([29.0, 30.0, 29.5])
  th[0, 5, 2] += np.deg2rad(10.0)
  r = sanity.physics_sanity(np.full((2, 30, 3), 100.0), LIMIT, what="original motion",
                            theta=th, theta_target=tg, joint_names=joints)
  assert r["failures"] == [] and len(r["warnings"]) == 1
  assert r["posture_error_joint_mean_deg"]["shoulder"] == pytest.approx(6.0)
  worst = r["posture_misses_worst"]
  assert worst[0] == {"rollout": [1], "keyframe": 21, "joint": "elbow",
                      "error_deg": pytest.approx(np.hypot(6.0, 30.0)),
                      "joint_error_deg": pytest.approx(30.0)}
  assert worst[1]["rollout"] == [0] and worst[1]["keyframe"] == 5
  assert all(not (w["rollout"] == [1] and w["keyframe"] in (20, 22)) for w in worst)
  w = r["warnings"][0]
  assert w.startswith("mean posture error ") and "worst joints (mean |Δθ|): shoulder 6.0°" in w
  assert "keyframe 21 of rollout 1 30.6° (elbow 30.0°)" in w
  assert "body.posture_range" in w and "experiment.motion.waypoints" in w
  assert "motor limit" not in w
  # The demo's held postures have no waypoints; pinned tensions are named as a cause.
  f = np.full((2, 30, 3), 100.0)
  f[:, :6, 0] = 600.0
  r = sanity.physics_sanity(f, LIMIT, what="held postures", theta=th, theta_target=tg,
                            joint_names=joints, keys=sanity.DEMO_KEYS)
  assert "waypoints" not in r["warnings"][1] and "body.posture_range" in r["warnings"][1]
  assert "the tensions at the motor limit may be why" in r["warnings"][1]
  json.dumps(r)


def test_the_ctrl_miss_is_judged_against_the_teachings_deviation():
  """The original motion 2° off θ_ref: a warning where the teachings deviate D < 4° from
  it on average (the miss exceeds D/2), none above."""
  tg = _targets(50)
  th = tg + np.deg2rad([2.0, 0.0])
  f = np.full((50, 3), 100.0)
  for D, warned in [(3.9, True), (4.1, False)]:
    r = sanity.physics_sanity(f, LIMIT, what="original motion", theta=th, theta_target=tg,
                              teaching_deviation_deg=D)
    assert r["posture_error_mean_deg"] == pytest.approx(2.0)
    assert r["teaching_deviation_mean_deg"] == D and r["failures"] == []
    assert bool(r["warnings"]) is warned
  w = sanity.physics_sanity(f, LIMIT, what="x", theta=th, theta_target=tg,
                            teaching_deviation_deg=3.9)["warnings"][0]
  assert "misses θ_ref by 2.00° on average, more than 50% of the teachings' mean deviation " \
         "D = 3.90°" in w and "E mostly compares that error" in w
  assert "experiment.teaching.max_force" in w and "experiment.body_model" in w
  assert sanity.SanityThresholds().warn_ctrl_miss_of_deviation == 0.5


def test_physics_reports_compute_D_from_the_teachings():
  """physics_reports: D from the teachings' θ — per limiter setting against its own
  original (comparison, sweep point: (L, N, T, J)) or paired (a task's variations);
  the original's f_ref feeds the motor-limit suggestion, not the teachings'."""
  T = 20
  theta_ref = _targets(T)
  original = np.stack([theta_ref + np.deg2rad([1.0, 0.0])] * 2)  # (L=2, T, 2): 1° off
  dev = np.deg2rad(np.array([[1.5, 1.9, 2.3], [1.0, 2.0, 3.3]]))  # (L, N), mean 2.0°
  teaching = original[:, None] + np.stack([dev, 0 * dev], -1)[:, :, None]  # (L, N, T, 2)
  assert sanity.teachings_deviation(teaching, original) == pytest.approx(2.0)
  assert sanity.teachings_deviation(teaching[:, 0], original) == pytest.approx(1.25)
  body = types.SimpleNamespace(unit={"motor_tension_limit": LIMIT},
                               spec=types.SimpleNamespace(muscle_names=("a", "b", "c"),
                                                          joint_names=("j0", "j1")))
  f_ref = np.full((T, 3), 100.0)
  f_ref[:, 1] = 700.0
  tension = np.broadcast_to(_pinned_b(T), (2, T, 3))
  for scale, warned in [(0.95, True), (1.05, False)]:  # D = 1.9° or 2.1° against a 1° miss
    orig, teach = sanity.physics_reports(
        body, original_tension=tension, original_theta=original, theta_ref=theta_ref,
        teaching_tension=np.full((2, 3, T, 3), 100.0), f_ref=f_ref,
        teaching_theta=original[:, None] + scale * (teaching - original[:, None]))
    assert orig["teaching_deviation_mean_deg"] == pytest.approx(2.0 * scale)
    assert any("misses θ_ref by 1.00°" in w for w in orig["warnings"]) is warned
    assert teach["warnings"] == [] and "teaching_deviation_mean_deg" not in teach
  assert orig["suggested_motor_tension_limit_n"] == 750.0  # 700 / 0.98 = 714 → 750
  assert "teachings' mean deviation D 2.10°" in sanity.format_sanity(orig)
