"""The "Bring your own MJCF" worked example (docs/model.md): ``tests/assets/planar_arm.xml``,
a small third-party-style tendon arm whose ``<default>`` holds actuator defaults (a main
``<muscle>`` with ctrlrange 0..1, a ``<position>`` kp class, an ``<intvelocity>`` class)
and whose own actuators sit on the muscle tendons.

Loading it gives plain force actuators; a short demo through the real runner holds its
postures with sane tensions; a wrong site name is reported with the asset's sites; the
run directories and tables the docs quote are the ones committed under docs/runs/.
"""

from __future__ import annotations

import csv
import json
import pathlib
import sys

import mujoco
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.runners import comparison, demo
from mjx_musc.runners.registry import load_config, load_run_config
from mjx_musc.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[1]
ASSET = ROOT / "tests" / "assets" / "planar_arm.xml"
MUSCLES = ("front_delt", "rear_delt", "brachialis", "triceps_lat", "biceps", "triceps_long")
JOINTS = ("shoulder_flex", "elbow_flex")
BODY = [f"body.mjcf={ASSET}", "body.force_site=fingertip", "body.record_sites=[wrist,fingertip]"]


def _cfg(**kw) -> mm.BodyConfig:
  return mm.BodyConfig(mjcf=str(ASSET), **{"force_site": "fingertip",
                                            "record_sites": ["wrist", "fingertip"], **kw})


@pytest.fixture(scope="module")
def planar() -> mm.Body:
  return mm.load_body(_cfg())


def test_asset_defaults_are_the_kind_that_broke_the_loader():
  """The asset as MuJoCo reads it: the main class's actuator default is a muscle
  (activation dynamics, ctrl limited to 0..1), ``servo`` a position servo (a bias),
  ``speed`` an integrated-velocity servo (an activation state); its own six actuators
  use them, so four of them carry activation states and none maps ctrl to force 1:1."""
  spec = mujoco.MjSpec.from_file(str(ASSET))
  main = spec.default.actuator
  assert main.dyntype == mujoco.mjtDyn.mjDYN_MUSCLE
  assert main.ctrllimited == mujoco.mjtLimited.mjLIMITED_TRUE
  np.testing.assert_allclose(main.ctrlrange, [0.0, 1.0])
  servo, speed = spec.find_default("servo").actuator, spec.find_default("speed").actuator
  assert servo.biastype == mujoco.mjtBias.mjBIAS_AFFINE and servo.gainprm[0] == 300.0
  assert speed.dyntype == mujoco.mjtDyn.mjDYN_INTEGRATOR and speed.actlimited
  m0 = spec.compile()
  assert m0.nu == 6 and m0.na == 4
  targets = {mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_TENDON, int(t))
             for t in m0.actuator_trnid[:, 0]}
  assert targets == set(MUSCLES)
  d = mujoco.MjData(m0)
  d.ctrl[:] = -1.0
  mujoco.mj_forward(m0, d)
  assert not np.allclose(d.actuator_force, -1.0)


def test_loading_installs_plain_force_actuators(planar):
  m, spec = planar.mj_model, planar.spec
  assert spec.muscle_names == MUSCLES and spec.joint_names == JOINTS
  names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
  assert sorted(names) == sorted(f"muscle:{n}" for n in MUSCLES)  # the originals are gone
  aid = np.asarray(spec.actuator_ids)
  assert m.na == 0 and (m.actuator_actnum[aid] == 0).all()
  assert (m.actuator_dyntype[aid] == mujoco.mjtDyn.mjDYN_NONE).all()
  assert (m.actuator_gaintype[aid] == mujoco.mjtGain.mjGAIN_FIXED).all()
  assert (m.actuator_biastype[aid] == mujoco.mjtBias.mjBIAS_NONE).all()
  np.testing.assert_array_equal(m.actuator_gainprm[aid, 0], 1.0)
  np.testing.assert_array_equal(m.actuator_biasprm[aid], 0.0)
  assert not m.actuator_ctrllimited[aid].any() and not m.actuator_forcelimited[aid].any()
  tendons = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, int(t))
             for t in m.actuator_trnid[aid, 0]]
  assert tuple(tendons) == MUSCLES
  d = mujoco.MjData(m)
  d.ctrl[np.asarray(spec.ctrl_ids)] = -1.0
  mujoco.mj_forward(m, d)
  np.testing.assert_allclose(d.actuator_force[aid], -1.0, rtol=0, atol=1e-12)
  # Sites and posture range as the docs say: no `hand`; the MJCF ranges shrunk by 10 %.
  assert m.site(spec.force_site_id).name == "fingertip"
  assert [m.site(i).name for i in spec.record_site_ids] == ["wrist", "fingertip"]
  np.testing.assert_allclose(np.rad2deg(spec.posture_low), [-15.0, 14.0], atol=1e-4)
  np.testing.assert_allclose(np.rad2deg(spec.posture_high), [105.0, 126.0], atol=1e-4)


def test_moment_arms_keep_their_sign_over_the_joint_ranges(planar):
  """Each muscle pulls its joints one way over the whole MJCF range (C MuJoCo, central
  differences of the path lengths): flexors flex, extensors extend, 3–70 mm."""
  m = planar.mj_model
  d = mujoco.MjData(m)
  sign = {"front_delt": (1, 0), "rear_delt": (-1, 0), "brachialis": (0, 1),
          "triceps_lat": (0, -1), "biceps": (1, 1), "triceps_long": (-1, -1)}
  tid = np.asarray(planar.spec.tendon_ids)
  for sh in np.linspace(-30, 120, 16):
    for el in np.linspace(0, 140, 15):
      arms = np.zeros((len(MUSCLES), 2))
      for j in range(2):
        for h in (1e-5, -1e-5):
          d.qpos[:] = np.deg2rad([sh, el])
          d.qpos[j] += h
          mujoco.mj_kinematics(m, d)
          mujoco.mj_tendon(m, d)
          arms[:, j] -= np.sign(h) * d.ten_length[tid] / 2e-5  # flexing shortens: > 0
      for i, name in enumerate(MUSCLES):
        for j in range(2):
          if sign[name][j] == 0:
            assert abs(arms[i, j]) < 1e-6
          else:
            assert 0.003 < sign[name][j] * arms[i, j] < 0.07, (name, j, sh, el, arms[i, j])


@pytest.mark.slow
def test_demo_holds_postures_with_sane_tensions(tmp_path):
  """The real demo runner, 3 scenarios × 2 s: the postures are held (pushes of up to
  50 N move the arm, it comes back), tensions stay well below the motor limit and the
  muscles are taut while nothing pushes.

  On ``backend=mjx`` its cost is this body's two programs (the holding commands' CTRL and
  the rollout), about 90 s of CPU cold; on a CPU (``auto``: C MuJoCo) neither compiles."""
  cfg = load_config(BODY + ["experiment=demo", "experiment.n_scenarios=3",
                            "experiment.n_keyframes=10", "experiment.n_plot=1",
                            "experiment.push_duration=[0.5,1.0]", "experiment.n_pushes=1",
                            f"run.dir={tmp_path / 'demo'}", "run.jax_cache_dir=null"])
  path = demo.run_demo(cfg, verbose=False)
  metrics = json.loads((path / "metrics.json").read_text())
  assert metrics["muscle_names"] == list(MUSCLES)
  rows = metrics["scenarios"]
  assert len(rows) == 3
  for r in rows:
    assert r["max_theta_err_deg"] < 30.0
    assert r["final_theta_err_deg"] < 1.0
    assert 20.0 <= r["max_tension_n"] < 400.0  # motor limit 600 N
  with np.load(path / "recording.npz") as rec, np.load(path / "scenarios.npz") as scen:
    tension, force = rec["tension"], np.linalg.norm(rec["external_force"], axis=-1)
    theta, theta_ref = rec["theta"], scen["theta_ref"]
  assert np.isfinite(tension).all() and tension.max() < 0.9 * 600.0
  quiet = force < 1e-6  # keyframes without a push: every muscle taut, posture held
  assert quiet.sum() >= 6
  assert (tension[quiet] > 10.0).all(), tension[quiet].min()
  err = np.rad2deg(np.abs(theta - theta_ref[:, None]))
  assert err[quiet].mean() < 1.0


def test_wrong_site_names_the_assets_sites():
  """The default ``force_site: hand`` does not exist here: the error names the field,
  the name, and sites that do exist (those on no tendon first); a near miss gets the right
  one suggested."""
  sites = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i)
           for m in [mujoco.MjModel.from_xml_path(str(ASSET))] for i in range(m.nsite)}
  assert {"wrist", "fingertip"} <= sites and "hand" not in sites
  with pytest.raises(ConfigError) as err:
    mm.load_body(mm.BodyConfig(mjcf=str(ASSET)))
  msg = str(err.value)
  assert msg.startswith("body.force_site: unknown site 'hand'")
  listed = msg.split("the model's sites: ")[1].split(", … (")[0].split(", ")
  assert listed and set(listed) <= sites
  # The sites no tendon passes through come first: where a human could push.
  assert {"wrist", "fingertip"} <= set(listed) and not listed[0].startswith(("o_", "i_"))
  assert f"({len(sites)} in all)" in msg
  with pytest.raises(ConfigError, match=r"body.force_site: unknown site 'finger_tip' "
                                        r"\(did you mean fingertip\?\)"):
    mm.load_body(_cfg(force_site="finger_tip"))
  with pytest.raises(ConfigError, match=r"body.record_sites: unknown site 'hand'"):
    mm.load_body(_cfg(record_sites=["wrist", "hand"]))


RUNS = {"byo_demo_cpu": "demo", "byo_comparison_exact_cpu": "comparison",
        "byo_comparison_mae_cpu": "comparison"}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_documented_runs_are_of_this_asset(name):
  """The run directories docs/model.md quotes: this asset, its sites, no arrays kept;
  the comparison E tables in the docs are the runs' own E_table.md."""
  path = ROOT / "docs" / "runs" / name
  cfg = load_run_config(path)
  assert cfg.experiment.kind == RUNS[name]
  assert cfg.body.mjcf == "tests/assets/planar_arm.xml" and cfg.body.force_site == "fingertip"
  assert not list(path.rglob("*.npz")) and not (path / "checkpoint").exists()
  if RUNS[name] == "comparison":
    table = (path / "E_table.md").read_text().strip()
    assert table in (ROOT / "docs" / "model.md").read_text()


# A comparison of the planar arm small enough for the limiter check: C rollouts, the exact
# body model, one teaching of a 2 s motion, limiter on only, ALL and NONE.
LIMITER = BODY + ["backend=c", "experiment.body_model=exact", "experiment.n_teachings=1",
                  "experiment.motion.duration=2.0", "experiment.motion.waypoints=[[0.4,0.5]]",
                  "experiment.motion.times=[0.0]", "experiment.teaching.n_pushes=1",
                  "experiment.teaching.push_duration=[0.5,1.0]", "experiment.limiter=[true]",
                  "experiment.methods=[ALL,NONE]", "experiment.video.enabled=false",
                  "controller.limiter.f_max=20", "run.jax_cache_dir=null"]


def test_a_limiter_the_original_motion_engages_stops_the_run(tmp_path, monkeypatch, capsys):
  """CTRL needs ~92 N of the planar arm's front_delt to follow its motion: at f_max = 20 N
  the limiter would relax the muscles where nobody pushes. The run stops before any
  rollout with one line naming controller.limiter.f_max and a value that would not engage
  (1.2 × the largest f_ref, rounded up to 10 N), exit 2; with run.physics_check=warn it
  goes on and marks every limiter-on row (E_table.csv, E_table.md, metrics.json)."""
  from mjx_musc import cli, runs
  monkeypatch.setattr(sys, "argv", ["mjx-musc", *LIMITER, f"run.dir={tmp_path / 'fail'}",
                                    "hydra/job_logging=none", "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == 2
  err = next(ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("mjx-musc:"))
  assert err.startswith("mjx-musc: config error: controller.limiter.f_max:"), err
  assert "controller.limiter.f_max=120" in err and "front_delt" in err
  assert not (tmp_path / "fail" / runs.COMPLETE).exists()
  assert not (tmp_path / "fail" / "teaching.npz").exists()  # stopped before the rollouts

  path = comparison.run_comparison(load_config(LIMITER + ["run.physics_check=warn",
                                                          f"run.dir={tmp_path / 'warn'}"]),
                                   verbose=False)
  check = json.loads((path / "metrics.json").read_text())["limiter_check"]
  assert check["engaged"] and check["f_ref_over_f_max"] and check["suggested_f_max_n"] == 120
  assert check["delta_l_e_orig_max_mm"] > 1.0  # the unpushed original's limiter relaxed
  with open(path / "E_table.csv") as f:
    rows = list(csv.DictReader(f))
  assert rows and all(r["limiter_engaged_in_original"] == "True" for r in rows)
  assert "Limiter-on rows: **controller.limiter.f_max" in (path / "E_table.md").read_text()
