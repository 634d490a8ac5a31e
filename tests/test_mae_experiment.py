"""The MAE experiment (``mjx-musc experiment=mae``): the real run function on a shrunken
config in a temp dir, its config errors, and the command line's dispatch to it.

The rollouts use tests/test_datasets.py's shapes (chunks of 3 scenarios × 2 keyframes,
2 pushes), so the collection shares its compiled rollout within the session.
"""

from __future__ import annotations

import csv
import json
import subprocess

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.model import datasets, mae
from mjx_musc.runners.mae import MAERunConfig
from mjx_musc.runners.registry import load_config, load_run_config
from mjx_musc.errors import ConfigError
from mjx_musc.runners.mae import run_mae
from cli_helpers import command, env  # tests/ is on sys.path

SMALL = ["experiment=mae", "run.jax_cache_dir=null",
         "experiment.data.n_scenarios=6", "experiment.data.n_keyframes=2",
         "experiment.data.batch_size=3", "experiment.data.keyframes_per_target=1",
         "experiment.data.move_keyframes=1", "experiment.data.n_pushes=2",
         "experiment.data.split=[0.5,0.17,0.33]", "experiment.data.analytic_samples=256",
         "experiment.network.hidden_sizes=[32,32]", "experiment.network.epochs=4",
         "experiment.network.batch_size=64", "experiment.network.warmup_steps=2",
         # CTRL's solve as the comparison's (tests/small_configs.py): the exact floor's
         # CTRL is its program.
         "experiment.ctrl.n_postures=3", "experiment.ctrl.reg=1e-8",
         "experiment.ctrl.move_keyframes=1", "experiment.ctrl.settle_keyframes=1",
         "experiment.online.n_scenarios=4", "experiment.online.n_keyframes=2",
         "experiment.online.steps=20", "experiment.online.curve=[1,2]", "experiment.n_plot=2"]


@pytest.fixture(scope="module")
def mae_run(tmp_path_factory):
  path = tmp_path_factory.mktemp("mae") / "run"
  cfg = load_config(SMALL + [f"run.dir={path}"])
  assert isinstance(cfg, MAERunConfig)
  return run_mae(cfg, verbose=False)


def test_run_writes_everything(mae_run, body):
  path = mae_run
  for name in ["config.yaml", "versions.json", "seed", "metrics.json", "loss_curves.csv",
               "loss_curves.png", "ctrl.csv", "ctrl.npz", "ctrl.png", "ctrl_joint_angles.png",
               "online_curve.csv", "online_curve.png", "data_train.npz", "data_val.npz",
               "data_test.npz", "data_online_uniform_update.npz",
               "data_online_uniform_test.npz", "data_online_single_muscle_update.npz",
               "data_online_single_muscle_test.npz",
               runs.COMPLETE]:
    assert (path / name).is_file(), name
  assert not (path / runs.FAILED).exists()
  for png in path.glob("*.png"):
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  cfg = load_run_config(path)
  assert isinstance(cfg, MAERunConfig) and cfg.experiment.network.epochs == 4
  with open(path / "loss_curves.csv") as f:
    rows = list(csv.DictReader(f))
  assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4]
  assert {"train_loss", "val_loss", "val_est_deg", "val_h_l_mm", "lr"} <= set(rows[0])


def test_metrics_are_measured(mae_run, body):
  m = json.loads((mae_run / "metrics.json").read_text())
  t = m["test"]
  test = datasets.load_dataset(mae_run / "data_test.npz")
  assert t["n_samples"] == len(test) and t["n_scenarios"] == test.scenarios.size == 2
  assert np.isfinite([t["est_mean_deg"], t["h_l_mean_mm"], t["h_f_mean_N"]]).all()
  # The reported EST error is the checkpoint's error on the saved test data.
  model = mae.load_mae(mae_run / "checkpoint", body=body)
  est = np.rad2deg(np.abs(np.asarray(mae.est(model, jnp.asarray(test.f), jnp.asarray(test.l)))
                          - test.theta)).mean()
  assert est == pytest.approx(t["est_mean_deg"], rel=1e-4)
  # Data split by rollout: no scenario in two parts.
  parts = [datasets.load_dataset(mae_run / f"data_{p}.npz").scenarios for p in
           ("train", "val", "test")]
  assert sum(p.size for p in parts) == 6
  assert len(set(np.concatenate(parts))) == 6
  c = m["ctrl"]
  assert c["n_postures"] == 3 and c["f_ref_all_ge_f_min"] is True
  assert c["f_ref_min_n"] >= 20.0 - 1e-3
  assert sum(c["theta_err_hist_deg"]) == 3
  assert np.isfinite([c["theta_err_mean_deg"], c["torque_residual_mean_rel"]]).all()
  with np.load(mae_run / "ctrl.npz", allow_pickle=False) as f:
    err = np.rad2deg(np.abs(f["theta"] - f["theta_ref"])).mean(axis=1)
  assert err.mean() == pytest.approx(c["theta_err_mean_deg"], rel=1e-5)
  o = m["online"]
  assert o["elastic_degradation"] == 0.8 and o["method"] == "elastic"
  assert np.isfinite(o["ctrl_nominal_deg"]) and o["ctrl_degraded_target_deg"] == pytest.approx(
      o["ctrl_nominal_deg"] + 0.3 * (o["ctrl_degraded_before_deg"] - o["ctrl_nominal_deg"]))
  assert set(o["changes"]) == {"uniform", "single_muscle"}
  for ch in o["changes"].values():
    assert [p["n_rollouts"] for p in ch["curve"]] == [1, 2]
    assert set(ch["other_methods"]) == {"full"}
    for point in [ch["before"], *ch["curve"], ch["other_methods"]["full"]]:
      assert np.isfinite([point[k] for k in ("ctrl_deg", "est_deg", "h_l_mm",
                                             "est_nominal_deg", "h_l_at_ctrl_mm",
                                             "G_rel_error_at_ctrl")]).all()
  u = o["changes"]["uniform"]
  assert o["ctrl_degraded_before_deg"] == u["before"]["ctrl_deg"]
  assert o["ctrl_degraded_after_deg"] == u["curve"][-1]["ctrl_deg"]
  assert o["est_nominal_before_deg"] == pytest.approx(t["est_mean_deg"], rel=1e-5)
  assert [p["n_rollouts"] for p in o["curve"]] == [1, 2]
  with open(mae_run / "online_curve.csv") as f:
    rows = list(csv.DictReader(f))
  assert len(rows) == 2 * (1 + 2 + 1)  # per change: before, the curve, full
  online = mae.load_mae(mae_run / "checkpoint_online", body=body)
  assert online.config == model.config and online.elastic is not None
  assert m["training"]["train_s"] > 0 and m["training"]["n_analytic_samples"] == 256


def test_completed_run_is_never_overwritten(mae_run):
  with pytest.raises(ConfigError, match="completed run"):
    run_mae(load_config(SMALL + [f"run.dir={mae_run}"]), verbose=False)


@pytest.mark.parametrize("override, match", [
    ("experiment.network.hidden_sizes=[0]", r"experiment\.network\.hidden_sizes"),
    ("experiment.network.activation=sigmoidish", r"experiment\.network\.activation"),
    ("experiment.online.curve=[8,64]", r"experiment\.online\.curve"),
    ("experiment.online.methods=[elastic,magic]", r"experiment\.online\.methods"),
    ("experiment.online.fault_softening=1.0", r"experiment\.online\.fault_softening"),
    ("experiment.data.split=[0.5,0.5]", r"experiment\.data\.split"),
    ("experiment.data.move_keyframes=9", r"experiment\.data\.move_keyframes"),
    ("experiment.online.elastic_degradation=1.5", r"experiment\.online\.elastic_degradation"),
    ("experiment.ctrl.n_postures=0", r"experiment\.ctrl\.n_postures"),
    ("experiment.ctrl.f_min=abc", r"experiment\.ctrl\.f_min: expected a number"),
])
def test_config_errors_name_the_field(override, match):
  with pytest.raises(ConfigError, match=match):
    load_config(["experiment=mae", override])


def test_a_fault_muscle_the_body_lacks_fails_before_any_work(tmp_path):
  path = tmp_path / "run"
  with pytest.raises(ConfigError, match=r"^experiment\.online\.fault_muscle: unknown muscle "
                                        r"'bicep' \(did you mean biceps\?\)"):
    run_mae(load_config(SMALL + ["experiment.online.fault_muscle=bicep", f"run.dir={path}"]),
            verbose=False)
  assert not (path / "data_train.npz").exists()


def test_yaml_defaults_equal_dataclass_defaults():
  assert load_config(["experiment=mae", "run.jax_cache_dir=null"]) == MAERunConfig()


def test_cli_rejects_unknown_mae_key():
  out = subprocess.run(command() + ["experiment=mae", "experiment.network.epoch=3"],
                       capture_output=True, text=True, env=env(), timeout=300)
  assert out.returncode == 2
  assert "experiment.network.epoch: unknown key; did you mean 'epochs'" in out.stderr


def test_gap_closed_known_answers():
  from mjx_musc.runners.mae_online import gap_closed
  g = gap_closed(np.array([1.0, 1.0, 1.0]), np.array([3.0, 3.0, 3.0]), np.array([2.0, 2.0, 2.0]))
  assert g == {"fraction": 0.5, "ci95_lo": 0.5, "ci95_hi": 0.5}
  rng = np.random.default_rng(0)
  nominal, before = rng.uniform(0.5, 1.0, 100), rng.uniform(1.5, 2.5, 100)
  g = gap_closed(nominal, before, nominal + 0.3 * (before - nominal))
  assert g["fraction"] == pytest.approx(0.7)
  assert g["ci95_lo"] == pytest.approx(0.7) and g["ci95_hi"] == pytest.approx(0.7)
  assert gap_closed(before, nominal, nominal)["fraction"] is None  # no gap opened
