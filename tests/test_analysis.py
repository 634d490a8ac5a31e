"""mjx_musc.report.analysis: loading runs, the notebooks' figures, the MAE over the workspace.

Run directories here are synthetic and tiny (2 limiter settings × 3 teachings × 2 methods
× 4 keyframes; a 2 × 3 sweep grid), written with the run code's own table functions
(``tables.e_table``, ``tables.sweep_table``) and real configs; the workspace tests use
a freshly initialised MAE on the default arm and the chunked posture-commands program the
data-set tests compile too.
"""

from __future__ import annotations

import json
import math
import os
import pathlib

import jax
import numpy as np
import pytest
from matplotlib.figure import Figure

from mjx_musc import batching, runs
from mjx_musc.model import datasets, mae
from mjx_musc.protocol import compensation
from mjx_musc.report import analysis, mae_analysis, tables
from mjx_musc.runners import sweep
from mjx_musc.runners.registry import load_config
from mjx_musc.schema import to_yaml
from mjx_musc.errors import ConfigError
from mjx_musc.sim.params import RealismConfig, sim_params

L, N, M, T, J, NM = 2, 3, 2, 4, 2, 3
METHODS = ["ALL", "NONE"]
JOINTS = ["j0", "j1"]
MUSCLES = ["m0", "m1", "m2"]


def _complete(path: pathlib.Path) -> None:
  (path / runs.COMPLETE).write_text("done\n")


@pytest.fixture(scope="module")
def cmp_run(tmp_path_factory) -> pathlib.Path:
  """A tiny, complete, synthetic comparison run directory."""
  path = tmp_path_factory.mktemp("cmp") / "run"
  path.mkdir()
  cfg = load_config(["experiment.n_teachings=3", "experiment.methods=[ALL,NONE]",
                     "experiment.plot_teaching=1", "experiment.body_model=exact"])
  (path / "config.yaml").write_text(to_yaml(cfg))
  rng = np.random.default_rng(0)
  theta_data = rng.normal(size=(L, N, T, J)).astype(np.float32)
  theta_rep = theta_data[:, :, None] + 0.01 * rng.normal(size=(L, N, M, T, J)).astype(np.float32)
  err = compensation.reproduction_error(theta_data[:, :, None], theta_rep)
  E, per_joint, series = (np.asarray(x) for x in (err.E, err.per_joint, err.series))
  valid = np.ones((L, N), bool)
  limiter = [False, True]
  rows = tables.e_table(E, METHODS, limiter, valid)
  runs.write_csv(path / "E_table.csv", rows)
  runs.write_csv(path / "E_paired.csv", tables.paired_table(E, METHODS, limiter, valid))
  runs.write_csv(path / "E_per_teaching.csv", [
      {"limiter": tables.LIMITER_LABELS[limiter[li]], "teaching": n, "method": m,
       "E_deg": float(E[li, n, mi]), "finite": True, "max_push_n": 10.0 + n,
       "teaching_deviation_deg": 1.0,
       **{f"E_{j}_deg": float(per_joint[li, n, mi, k]) for k, j in enumerate(JOINTS)}}
      for li in range(L) for n in range(N) for mi, m in enumerate(METHODS)])
  sig = lambda *shape: rng.normal(size=shape).astype(np.float32)
  runs.save_npz(path / "teaching.npz", {
      "theta_ref": sig(T, J), "l_ref": sig(T, NM), "f_ref": 50 + sig(T, NM),
      "original_theta": sig(L, T, J), "limiter_enabled": np.array([0.0, 1.0], np.float32),
      "teaching_theta": theta_data, "teaching_l": sig(L, N, T, NM),
      "teaching_f": sig(L, N, T, NM), "teaching_tension": 50 + sig(L, N, T, NM),
      "teaching_delta_l_e": 1e-3 * sig(L, N, T, NM), "teaching_external_force": sig(L, N, T, 3),
      "delta_l_h": 1e-3 * sig(L, N, T, NM), "delta_l_s": 1e-3 * sig(L, N, T, NM),
      "theta_est": theta_data + 0.1, "joint_names": np.asarray(JOINTS),
      "muscle_names": np.asarray(MUSCLES)})
  runs.save_npz(path / "reproduction.npz", {
      "methods": np.asarray(METHODS), "limiter_enabled": np.array([0.0, 1.0], np.float32),
      "valid": valid, "theta_rep": theta_rep, "E": E, "E_per_joint": per_joint,
      "E_series": series})
  runs.write_json(path / "metrics.json", {"ranking": {"off": "ALL > NONE"},
                                          "backend": "cpu", "device": "cpu"})
  _complete(path)
  return path


AXES = {"controller.limiter.f_max": [60.0, 100.0], "controller.stiffness": [2.5e4, 5e4, 1e5]}


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory) -> pathlib.Path:
  """A tiny, complete, synthetic sweep run directory (2 × 3 grid, limiter on)."""
  path = tmp_path_factory.mktemp("sweep") / "run"
  path.mkdir()
  cfg = load_config(["experiment=sweep", "experiment.n_teachings=3", "experiment.teachings=[2]",
                     "experiment.methods=[ALL,NONE]", "experiment.limiter=[true]",
                     "experiment.body_model=exact", "~experiment.axes.experiment",
                     "experiment.axes.controller.limiter.f_max=[60,100]",
                     "experiment.axes.controller.stiffness=[2.5e4,5e4,1e5]"])
  (path / "config.yaml").write_text(to_yaml(cfg))
  axes = {k: list(v) for k, v in AXES.items()}
  points = sweep.sweep_points(axes)
  E = np.random.default_rng(1).uniform(1, 3, size=(len(points), 1, 3, 2)).astype(np.float32)
  valid = np.ones(E.shape[:3], bool)
  rows = tables.sweep_table(E, valid, METHODS, [True], points, [2, 3])
  runs.write_csv(path / "sweep.csv", rows)
  runs.save_npz(path / "E.npz", {
      "E": E, "E_per_joint": np.repeat(E[..., None], J, -1), "valid": valid,
      "axis_names": np.asarray(list(axes)),
      "point_values": np.asarray([[p[k] for k in axes] for p in points]),
      "methods": np.asarray(METHODS), "limiter": np.asarray([True])})
  runs.write_json(path / "metrics.json", {"axes": axes, "points": len(points), "excluded": [],
                                          "teaching": {"rollout_programs_compiled": 1}})
  _complete(path)
  return path


# ------------------------------------------------------------------------ tables, finding


def test_read_table_gives_numbers_back(tmp_path):
  rows = [{"method": "W-HS", "n": 4, "mean": 1.25, "nan": float("nan"), "ok": True,
           "big": 1e5}]
  runs.write_csv(tmp_path / "t.csv", rows)
  (back,) = analysis.read_table(tmp_path / "t.csv")
  assert back["method"] == "W-HS" and back["n"] == 4 and isinstance(back["n"], int)
  assert back["mean"] == 1.25 and math.isnan(back["nan"]) and back["ok"] is True
  assert back["big"] == 1e5
  assert analysis.select([back, {**back, "n": 5}], n=5) == [{**back, "n": 5}]
  text = analysis.format_rows([back], ["method", "mean"])
  assert text.splitlines() == ["method   mean", "  W-HS  1.250"]
  assert analysis.format_rows([]) == "(no rows)\n"


def test_latest_run_and_run_from_env_and_figures_dir(tmp_path, monkeypatch):
  monkeypatch.chdir(tmp_path)
  monkeypatch.delenv("MJX_MUSC_RUN", raising=False)
  monkeypatch.delenv("MJX_MUSC_FIGURES", raising=False)
  with pytest.raises(FileNotFoundError, match="no complete comparison run.*make_small_results"):
    analysis.latest_run("comparison")
  old, new, partial = (tmp_path / "runs" / "comparison" / s for s in ("a", "b", "c"))
  for p in (old, new, partial):
    p.mkdir(parents=True)
  _complete(old)
  _complete(new)
  os.utime(old / runs.COMPLETE, (1, 1))  # finished long ago
  (new / "checkpoint").mkdir()
  assert analysis.latest_run("comparison") == new
  assert analysis.latest_run("comparison", require=["checkpoint"]) == new
  (new / "checkpoint").rmdir()
  with pytest.raises(FileNotFoundError, match="holding"):
    analysis.latest_run("comparison", require=["checkpoint"])
  monkeypatch.chdir(tmp_path / "runs")  # as from notebooks/: ../runs
  assert analysis.latest_run("comparison") == new
  assert analysis.run_from_env("MJX_MUSC_RUN", "comparison") == new
  monkeypatch.setenv("MJX_MUSC_RUN", str(old))
  assert analysis.run_from_env("MJX_MUSC_RUN", "comparison") == old
  monkeypatch.setenv("MJX_MUSC_RUN", str(tmp_path / "nothing"))
  with pytest.raises(FileNotFoundError, match="MJX_MUSC_RUN"):
    analysis.run_from_env("MJX_MUSC_RUN", "comparison")
  # Figures go next to the run (never into a complete run), or to $MJX_MUSC_FIGURES.
  assert analysis.figures_dir(old) == old.with_name("a.analysis") and old.with_name(
      "a.analysis").is_dir()
  monkeypatch.setenv("MJX_MUSC_FIGURES", str(tmp_path / "figs"))
  assert analysis.figures_dir(old) == tmp_path / "figs" and (tmp_path / "figs").is_dir()
  assert [p.name for p in runs.iter_runs(tmp_path / "runs", "comparison")] == ["a", "b"]


# ---------------------------------------------------------------------------- comparison


def test_load_comparison(cmp_run, tmp_path):
  run = analysis.load_comparison(cmp_run)
  assert run.methods == METHODS and run.limiter == [False, True]
  assert run.limiter_labels == ["off", "on"] and run.n_teachings == N
  assert run.joint_names == JOINTS and run.muscle_names == MUSCLES
  np.testing.assert_allclose(run.time, 0.2 * np.arange(1, T + 1))
  assert run.valid.shape == (L, N) and run.config.experiment.plot_teaching == 1
  assert [(r["limiter"], r["method"]) for r in run.table] == [
      ("off", "ALL"), ("off", "NONE"), ("on", "ALL"), ("on", "NONE")]
  assert len(run.per_teaching) == L * N * M and run.paired[0]["reference"] == "ALL"
  assert analysis.limiter_index(run, "on") == 1 and analysis.limiter_index(run, False) == 0
  with pytest.raises(ValueError, match="'off' or 'on'"):
    analysis.limiter_index(run, "maybe")
  # Not complete, or not a comparison run: a clear error.
  bare = tmp_path / "bare"
  bare.mkdir()
  with pytest.raises(ConfigError, match="not a complete run"):
    analysis.load_comparison(bare)
  _complete(bare)
  with pytest.raises(ConfigError, match="not a comparison run directory"):
    analysis.load_comparison(bare)
  with pytest.raises(FileNotFoundError):
    analysis.load_comparison(tmp_path / "none")


def test_comparison_figures_draw_the_saved_numbers(cmp_run):
  run = analysis.load_comparison(cmp_run)
  figs = analysis.comparison_figures(run)
  assert list(figs) == ["E_bars", "error_series_mean", "error_series_teaching",
                        "teaching_joint_angles", "E_vs_deviation"]
  assert all(isinstance(f, Figure) for f in figs.values())
  # The bars are the table's means, limiter off then on.
  for ax, label in zip(figs["E_bars"].axes, ["off", "on"]):
    heights = [p.get_height() for p in ax.patches]
    want = [r["mean_deg"] for r in run.table if r["limiter"] == label]
    np.testing.assert_allclose(heights, want, rtol=1e-5)
  # One teaching's series: the saved E_series of the run's plot_teaching (1).
  line = figs["error_series_teaching"].axes[0].lines[0]
  np.testing.assert_allclose(line.get_ydata(), run.reproduction["E_series"][0, 1, 0])
  assert "teaching 1" in figs["teaching_joint_angles"].get_suptitle()
  assert "teaching 2" in analysis.comparison_figures(run, 2)["teaching_joint_angles"].get_suptitle()
  # E against the teaching's magnitude D (from the saved arrays): limiter off and on.
  D = tables.deviation_deg(run.teaching["teaching_theta"], run.teaching["original_theta"])
  off = figs["E_vs_deviation"].axes[0]
  np.testing.assert_allclose(off.collections[0].get_offsets()[:, 0], D[0], rtol=1e-6)
  with pytest.raises(ValueError, match="out of range"):
    analysis.comparison_figures(run, N)


def test_one_teaching_in_detail(cmp_run, tmp_path):
  run = analysis.load_comparison(cmp_run)
  fig = analysis.teaching_joint_angles_figure(run, 2, "off", methods=["NONE"])
  labels = [ln.get_label() for ln in fig.axes[0].lines]
  assert labels == ["θ_ref", "original", "teaching θ_data", "NONE θ_rep"]
  np.testing.assert_allclose(fig.axes[1].lines[3].get_ydata(),
                             np.rad2deg(run.reproduction["theta_rep"][0, 2, 1, :, 1]), rtol=1e-6)
  with pytest.raises(ValueError, match="not in the run"):
    analysis.teaching_joint_angles_figure(run, 0, "on", methods=["W-XX"])
  rows = analysis.teaching_summary(run, 1)
  assert len(rows) == L * M and {r["teaching"] for r in rows} == {1}
  for label in ("off", "on"):
    block = sorted((r for r in rows if r["limiter"] == label), key=lambda r: r["rank"])
    assert [r["rank"] for r in block] == [1, 2] and block[0]["E_deg"] <= block[1]["E_deg"]
  figs = analysis.teaching_figures(run, 1)
  assert list(figs) == ["joint_angles", "error_series", "external_force", "tensions",
                        "compensation_terms"]
  assert figs["tensions"].get_suptitle().endswith("teaching 1, limiter on")
  terms = analysis.teaching_figures(run, 1, "off")["compensation_terms"]
  np.testing.assert_allclose(terms.axes[1].lines[2].get_ydata(),
                             1e3 * run.teaching["delta_l_h"][0, 1, :, 2], rtol=1e-6)
  np.testing.assert_allclose(terms.axes[3].lines[0].get_ydata(),
                             np.full(T, np.rad2deg(0.1)), rtol=1e-4)  # θ_est = θ_data + 0.1
  paths = analysis.save_figures(figs, tmp_path / "out", prefix="t1_")
  assert [p.name for p in paths][0] == "t1_joint_angles.png"
  assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
  analysis.show(figs)  # outside IPython: nothing, no error


# ---------------------------------------------------------------------------------- sweep


def test_load_sweep_and_slices(sweep_run):
  run = analysis.load_sweep(sweep_run)
  assert run.axes == list(AXES) and run.methods == METHODS and run.limiter == [True]
  assert len(run.points) == 6 and run.teaching_counts == [2, 3] and run.n_teachings == 3
  assert run.points[4] == {"controller.limiter.f_max": 100.0, "controller.stiffness": 5e4}
  assert run.base == {"controller.limiter.f_max": 100.0, "controller.stiffness": 5e4}
  ids = analysis.slice_points(run.points, "controller.stiffness",
                              {"controller.limiter.f_max": 70.0})  # nearest: 60
  assert ids == [0, 1, 2]
  assert analysis.slice_points(run.points, list(AXES), {}) == list(range(6))
  with pytest.raises(KeyError, match="controller.limiter.f_max"):
    analysis.slice_points(run.points, "controller.stiffness", {})
  with pytest.raises(ConfigError, match="not a sweep run"):
    analysis.load_sweep(_not_sweep(sweep_run))


def _not_sweep(sweep_run: pathlib.Path) -> pathlib.Path:
  path = sweep_run.parent / "not_a_sweep"
  path.mkdir(exist_ok=True)
  _complete(path)
  return path


def test_sweep_figures_draw_the_table(sweep_run):
  run = analysis.load_sweep(sweep_run)
  figs = analysis.sweep_axis_figures(run)
  assert list(figs) == list(AXES)
  # E against K at the base f_max (100 N): points 3, 4, 5; ALL's line is their means.
  line = figs["controller.stiffness"].axes[0].lines[0]
  want = [r["mean_deg"] for r in analysis.select(run.rows, n_teachings=3, method="ALL")
          if r["point"] in (3, 4, 5)]
  np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-5)
  low = analysis.sweep_axis_figures(run, at={"controller.limiter.f_max": 60},
                                    n_teachings=2)["controller.stiffness"]
  assert "controller.limiter.f_max=60" in low.get_suptitle() and "2 teachings" in low.get_suptitle()
  with pytest.raises(ValueError, match="tabulated"):
    analysis.sweep_axis_figures(run, n_teachings=5)
  with pytest.raises(KeyError, match="not axes"):
    analysis.sweep_axis_figures(run, at={"controller.f_bias": 1.0})
  # The grid of one method's means is the E array's mean over teachings.
  x, y, g = analysis.e_grid(run, "controller.stiffness", "controller.limiter.f_max", "NONE", "on")
  np.testing.assert_allclose(x, AXES["controller.stiffness"])
  np.testing.assert_allclose(y, AXES["controller.limiter.f_max"])
  np.testing.assert_allclose(g, run.arrays["E"][:, 0, :, 1].mean(-1).reshape(2, 3), rtol=1e-5)
  heat = analysis.e_heatmap_figure(run, "controller.stiffness", "controller.limiter.f_max",
                                   relative_to="NONE")
  np.testing.assert_allclose(heat.axes[1].images[0].get_array(), np.ones((2, 3)), rtol=1e-6)
  with pytest.raises(ValueError, match="no rows"):
    analysis.e_grid(run, "controller.stiffness", "controller.limiter.f_max", "ALL", "off")
  counts = analysis.e_vs_teachings_figure(run, 4)
  np.testing.assert_allclose(counts.axes[0].lines[0].get_xdata(), [2, 3])
  with pytest.raises(ValueError, match="out of range"):
    analysis.e_vs_teachings_figure(run, 6)


# ------------------------------------------------------------------------------------ MAE


@pytest.fixture(scope="module")
def tiny_mae(body) -> mae.MAEModel:
  nominal = sim_params(body, realism=RealismConfig(enabled=False))
  ds = datasets.analytic_samples(body, nominal, n_samples=8, seed=0)
  return mae.init_model(mae.MAEConfig(hidden_sizes=(8,)), mae.fit_normalizer(ds),
                        n_joints=len(body.spec.joint_names), n_muscles=body.n_muscles,
                        joint_names=body.spec.joint_names, muscle_names=body.spec.muscle_names)


def test_posture_grid(body):
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  thetas, x, y = mae_analysis.posture_grid(body, ("shoulder_flex", 3), (3, 2),
                                       at={"forearm_rot": 0.0})
  assert thetas.shape == (6, 5) and thetas.dtype == np.float32
  np.testing.assert_allclose(x, np.linspace(lo[0], hi[0], 3))
  np.testing.assert_allclose(y, [lo[3], hi[3]])
  grid = thetas.reshape(2, 3, 5)
  np.testing.assert_allclose(grid[1, 2, [0, 3]], [hi[0], hi[3]], rtol=1e-6)  # row iy·nx + ix
  np.testing.assert_allclose(grid[..., 4], lo[4], rtol=1e-6)  # at 0: low end
  np.testing.assert_allclose(grid[..., 1], 0.5 * (lo[1] + hi[1]), rtol=1e-6)  # mid-range
  with pytest.raises(ValueError, match="two different joints"):
    mae_analysis.posture_grid(body, (0, "shoulder_flex"))
  with pytest.raises(ValueError, match="unknown joint 'wrist'"):
    mae_analysis.posture_grid(body, ("wrist", 0))


def test_static_samples_are_the_exact_held_posture(body, default_params):
  thetas, _, _ = mae_analysis.posture_grid(body, (0, 3), 2)
  params = default_params.replace(realism=default_params.realism.replace(
      sensor_bias=default_params.realism.sensor_bias + 2.0))  # the load cells read +2 N
  ds = mae_analysis.static_samples(body, params, thetas, f_min=25.0)
  assert len(ds) == 4 and ds.n_muscles == body.n_muscles and ds.n_joints == 5
  np.testing.assert_array_equal(ds.theta, thetas)
  f_true = ds.f - 2.0
  assert f_true.min() >= 25.0 - 1e-3  # co-contraction at least f_min
  # l = L(θ) − g⁻¹(f): the program datasets.analytic_samples computes its lengths with.
  l = batching.map_chunks(lambda th, f: datasets._static_lengths(body, params, th, f),
                          ds.theta, f_true)
  np.testing.assert_allclose(ds.l, np.asarray(l), atol=1e-6)
  # On C MuJoCo (the MAE notebook on a CPU): the same samples within the engines' agreement.
  ds_c = mae_analysis.static_samples(body, params, thetas, f_min=25.0, backend="c")
  assert ds_c.metadata["backend"] == "c" and ds.metadata["backend"] == "mjx"
  np.testing.assert_array_equal(ds_c.theta, ds.theta)
  np.testing.assert_allclose(ds_c.l, ds.l, atol=5e-5)
  np.testing.assert_allclose(ds_c.f, ds.f, atol=0.1)


def test_mae_errors_and_workspace_grid(body, default_params, tiny_mae, tmp_path):
  grid = mae_analysis.workspace_grid(tiny_mae, body, default_params, ("shoulder_flex", "elbow_flex"),
                                 (2, 3), at={"shoulder_rot": 0.25})
  assert grid.joints == ("shoulder_flex", "elbow_flex")
  assert grid.at["shoulder_rot"] == 0.25 and math.isnan(grid.at["elbow_flex"])
  assert grid.x.shape == (2,) and grid.y.shape == (3,) and grid.est_map.shape == (3, 2)
  d, e = grid.data, grid.errors
  th = mae.est(tiny_mae, d.f, d.l)
  np.testing.assert_allclose(e.est, np.rad2deg(np.abs(np.asarray(th) - d.theta)), rtol=1e-4,
                             atol=1e-4)
  np.testing.assert_allclose(e.h_l, 1e3 * np.abs(np.asarray(mae.h_l(tiny_mae)(d.theta, d.f)) - d.l),
                             rtol=1e-4, atol=1e-4)
  np.testing.assert_allclose(grid.est_map[2, 1], np.linalg.norm(e.est[5]), rtol=1e-6)
  np.testing.assert_allclose(grid.h_f_map.ravel(), e.h_f.mean(-1), rtol=1e-6)
  s = e.summary()
  ev = mae.evaluate(tiny_mae, d)  # the library's own summary of the same samples
  assert s["n_samples"] == 6
  for key in ("est_mean_deg", "est_norm_mean_deg", "h_l_mean_mm", "h_f_mean_N"):
    assert s[key] == pytest.approx(ev[key], rel=1e-4), key
  figs = {"ws": mae_analysis.workspace_figure(grid, samples=d.theta),
          "by": mae_analysis.error_by_joint_figure(e, body.spec.joint_names, bins=2)}
  assert len(figs["ws"].axes) == 6  # 3 maps + colour bars
  assert all(p.stat().st_size > 0 for p in analysis.save_figures(figs, tmp_path))
  small = datasets.Dataset(theta=d.theta[:, :2], f=d.f, l=d.l, scenario=d.scenario,
                           keyframe=d.keyframe, external_force=d.external_force)
  with pytest.raises(ConfigError, match="2 joints"):
    mae_analysis.mae_errors(tiny_mae, small)


def test_run_checkpoint_and_load_run_mae(tiny_mae, tmp_path):
  run = tmp_path / "run"
  run.mkdir()
  cfg = load_config(["experiment.n_teachings=2", "realism.sensor_bias=1.5"])
  (run / "config.yaml").write_text(to_yaml(cfg))
  mae.save_mae(run / "checkpoint", tiny_mae)
  assert mae_analysis.run_checkpoint(run) == run / "checkpoint"
  assert mae_analysis.run_checkpoint(run / "checkpoint") == run / "checkpoint"
  user = tmp_path / "user"  # a run that loaded the checkpoint (experiment.mae.checkpoint)
  user.mkdir()
  (user / "metrics.json").write_text(json.dumps({"mae": {"checkpoint": str(run / "checkpoint")}}))
  assert mae_analysis.run_checkpoint(user) == run / "checkpoint"
  exact = tmp_path / "exact"
  exact.mkdir()
  (exact / "metrics.json").write_text("{}")
  with pytest.raises(ConfigError, match="body_model=exact"):
    mae_analysis.run_checkpoint(exact)
  loaded = mae_analysis.load_run_mae(run)
  assert loaded.checkpoint == run / "checkpoint" and loaded.config.experiment.n_teachings == 2
  np.testing.assert_allclose(np.asarray(loaded.params.realism.sensor_bias), 1.5)
  for a, b in zip(jax.tree.leaves(loaded.model.params), jax.tree.leaves(tiny_mae.params)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
