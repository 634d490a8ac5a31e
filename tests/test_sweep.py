"""Parameter sweeps (mjx_musc.runners.sweep): one compiled program for any number of points,
results equal to separate comparison runs of the same points, the tidy table, figures and
bad axes.

Shapes: MJX rollouts (``backend=mjx``), the exact body model, a 1 s motion (5 keyframes),
2 teachings with the limiter on, methods ALL and NONE, rollouts in chunks of 3 (the comparison's whole batch, so the
sweep and the separate runs go through the same compiled program).
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.report import tables
from mjx_musc.runners import comparison, sweep
from mjx_musc.runners.registry import load_config
from mjx_musc.runners.sweep import SweepRunConfig
from mjx_musc.errors import ConfigError

START = "[0.15,0.85,0.75,0.85,0.3]"
# backend=mjx: what this file checks (one compiled program) is MJX's; on a CPU the
# default (auto) would step C MuJoCo, which compiles no rollout program.
BASE = ["backend=mjx", "run.jax_cache_dir=null", "experiment.n_teachings=2", "experiment.teachings=[1]",
        "experiment.motion.duration=4.0", f"experiment.motion.waypoints=[{START}]",
        "experiment.motion.times=[0.0]", "experiment.teaching.n_pushes=1",
        "experiment.teaching.push_duration=[0.5,1.0]", "experiment.teaching.max_force=30",
        "experiment.body_model=exact", "experiment.methods=[ALL,NONE]",
        "experiment.limiter=[true]", "experiment.batch_size=3"]
# 2 × 2 × 4 values: 16 points. The motion is test_comparison's length (4 s, 20 keyframes):
# with the exact body model its compensation-terms program is the comparison's.
AXES = ["experiment.axes.controller.limiter.f_max=[40,100]",
        "experiment.axes.controller.stiffness=[5e4,2e5]",
        "experiment.axes.experiment.teaching.force_scale=[0.5,1,1.5,2]"]
N_POINTS = 16


def _sweep(path, extra=()):
  cfg = load_config(["experiment=sweep"] + BASE + list(extra) + [f"run.dir={path}"])
  assert isinstance(cfg, SweepRunConfig)
  return sweep.run_sweep(cfg, verbose=False)


def _rows(path, name="sweep.csv"):
  with open(path / name) as f:
    return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
  return _sweep(tmp_path_factory.mktemp("sweep") / "grid", AXES)


def test_sweep_of_16_points_compiles_one_rollout_program(grid_run, tmp_path):
  metrics = json.loads((grid_run / "metrics.json").read_text())
  assert metrics["points"] == N_POINTS
  assert metrics["teaching"]["rollout_programs_compiled"] == 1
  # Other values and another number of points: the same program, nothing compiled.
  again = _sweep(tmp_path / "other", [
      "experiment.axes.controller.limiter.f_max=[50,90]",
      "experiment.axes.controller.stiffness=[8e4]",
      "experiment.axes.experiment.teaching.force_scale=[1.2]"])
  m2 = json.loads((again / "metrics.json").read_text())
  assert m2["points"] == 2 and m2["teaching"]["rollout_programs_compiled"] == 0
  # The tendon-path check (MJX's recorded L against C MuJoCo's L(θ)) ran on both
  # rollout kinds and found MJX's float32 paths where C's are (robust wrap: ~1e-6 m).
  for rep in metrics["physics_check"]:
    assert rep["path_jumps"] == 0 and rep["path_jump_max_mm"] < 0.01, rep


def test_sweep_writes_a_tidy_table_and_figures(grid_run):
  for name in ["sweep.csv", "sweep_points.csv", "E.npz", "metrics.json", "config.yaml",
               runs.COMPLETE, "E_vs_controller.limiter.f_max.png",
               "E_vs_controller.stiffness.png", "E_vs_experiment.teaching.force_scale.png"]:
    assert (grid_run / name).is_file(), name
  rows = _rows(grid_run)
  # point × n_teachings {1, 2} × limiter {on} × method {ALL, NONE}
  assert len(rows) == N_POINTS * 2 * 1 * 2
  keys = {"point", "controller.limiter.f_max", "controller.stiffness",
          "experiment.teaching.force_scale", "n_teachings", "limiter", "method", "n",
          "mean_deg", "ci95_low_deg", "ci95_high_deg", "median_deg", "rank", "ratio_to_NONE",
          "ratio_none_lo", "ratio_none_hi", "deviation_deg", "body_model"}
  assert keys <= set(rows[0])
  assert "ratio_to_THETA" not in rows[0]  # THETA not swept here
  full = [r for r in rows if r["n_teachings"] == "2"]
  assert all(r["n"] == "2" and np.isfinite(float(r["mean_deg"])) for r in full)
  for r in full:  # NONE against itself [1, 1]; ALL's point ratio inside its CI
    lo, ratio, hi = (float(r[k]) for k in ("ratio_none_lo", "ratio_to_NONE", "ratio_none_hi"))
    assert lo <= ratio <= hi and (r["method"] != "NONE" or lo == hi == 1.0)
  points = {(r["controller.limiter.f_max"], r["controller.stiffness"],
             r["experiment.teaching.force_scale"]) for r in rows}
  assert len(points) == N_POINTS
  arrays = runs.load_npz(grid_run / "E.npz")
  assert arrays["E"].shape == (N_POINTS, 1, 2, 2) and arrays["valid"].all()
  # D per teaching in E.npz; sweep.csv holds its mean over the row's teachings.
  assert arrays["deviation_deg"].shape == (N_POINTS, 1, 2)
  for r in full[:4]:
    d = arrays["deviation_deg"][int(r["point"]), 0]
    assert float(r["deviation_deg"]) == pytest.approx(d.mean(), rel=1e-5)  # CSV: 6 digits
  assert {r["body_model"] for r in rows} == {json.loads(
      (grid_run / "metrics.json").read_text())["body_model"]}
  # The number-of-teachings axis is the prefix of the same teachings.
  one = {(r["point"], r["method"]): float(r["mean_deg"]) for r in rows if r["n_teachings"] == "1"}
  for (p, m), v in one.items():
    assert v == pytest.approx(arrays["E"][int(p), 0, 0, ["ALL", "NONE"].index(m)], rel=1e-5)
  # Larger pushes move the arm more: NONE's E grows with the force scale (others fixed).
  none = {(float(r["controller.limiter.f_max"]), float(r["controller.stiffness"]),
           float(r["experiment.teaching.force_scale"])): float(r["mean_deg"])
          for r in full if r["method"] == "NONE"}
  line = [none[(100.0, 5e4, s)] for s in (0.5, 1.0, 1.5, 2.0)]
  assert line == sorted(line)


@pytest.mark.parametrize("point", [0, pytest.param(13, marks=pytest.mark.slow)])
def test_sweep_points_equal_separate_runs(grid_run, tmp_path, point):
  """A point of the sweep = a comparison run with that point's values as overrides."""
  pts = _rows(grid_run, "sweep_points.csv")
  values = pts[point]
  over = [f"controller.limiter.f_max={values['controller.limiter.f_max']}",
          f"controller.stiffness={values['controller.stiffness']}",
          f"experiment.teaching.force_scale={values['experiment.teaching.force_scale']}"]
  base = [a for a in BASE if not a.startswith("experiment.teachings")]
  # f_max = 40 N is below the original's CTRL tensions (up to 86 N): a comparison run stops
  # there (the limiter against the body) unless told to go on, as a sweep point does.
  cfg = load_config(base + over + [f"run.dir={tmp_path / 'single'}", "run.physics_check=warn"])
  path = comparison.run_comparison(cfg, verbose=False)
  single = runs.load_npz(path / "reproduction.npz")
  E = runs.load_npz(grid_run / "E.npz")["E"][point]  # (L, N, M)
  np.testing.assert_allclose(single["E"], E, rtol=0, atol=1e-6)


def test_sweep_table_ratio_cis_and_ties():
  """The sweep's rows are the comparison's e_table per point: ratio CIs, and ranks with its
  tie rule (identical commands; a paired CI that includes 0)."""
  ref = np.array([1.0, 2.0, 3.0, 4.0])
  noise = np.array([0.3, -0.3, -0.3, 0.3])
  E = np.stack([np.stack([0.5 * ref, 0.5 * ref + 0.01 + noise, ref], -1),   # point 0
                np.stack([0.5 * ref, 0.6 * ref, ref], -1)])[:, None]        # point 1
  valid = np.ones(E.shape[:3], bool)
  names = ["ALL", "W-HS", "NONE"]
  points = [{"controller.stiffness": 5e4}, {"controller.stiffness": 1e5}]
  rows = tables.sweep_table(E, valid, names, [True], points, [4])
  rank = {(r["point"], r["method"]): r["rank"] for r in rows}
  assert [rank[(0, m)] for m in names] == [1, 1, 3]  # paired CI of W-HS − ALL includes 0
  assert [rank[(1, m)] for m in names] == [1, 2, 3]  # 0.1·E apart on every teaching
  r = next(r for r in rows if r["point"] == 1 and r["method"] == "W-HS")
  assert r["ratio_none_lo"] == pytest.approx(0.6) == r["ratio_none_hi"]
  same = [[{frozenset({"ALL", "W-HS"})}], [{frozenset({"ALL", "W-HS"})}]]
  rows = tables.sweep_table(E, valid, names, [True], points, [4], identical=same)
  assert {r["rank"] for r in rows if r["method"] in ("ALL", "W-HS")} == {1}


def test_bad_axes_are_config_errors(tmp_path):
  with pytest.raises(ConfigError, match=r"experiment.axes.experiment.n_teachings: not a "
                     r"sweepable parameter.*multirun"):
    _sweep(tmp_path / "a", ["+experiment.axes.experiment.n_teachings=[2,4]"])
  with pytest.raises(ConfigError, match=r"experiment.axes.*point.*elastic_degradation"):
    _sweep(tmp_path / "b", ["+experiment.axes.realism.elastic_degradation=[0.1,1.5]"])
  with pytest.raises(ConfigError, match=r"experiment.axes: with experiment.grid=false"):
    _sweep(tmp_path / "c", AXES[:1] + ["experiment.axes.controller.stiffness=[1e5]",
                                       "experiment.grid=false"])
  with pytest.raises(ConfigError, match=r"experiment.teachings"):
    _sweep(tmp_path / "d", ["experiment.teachings=[5]"])
  # the regime study's axes: a negative force scale, K <= 0, a body model outside {mae, exact}
  with pytest.raises(ConfigError, match=r"experiment.axes.*point.*force_scale must be >= 0"):
    _sweep(tmp_path / "e", ["experiment.axes.experiment.teaching.force_scale=[-1,1]"])
  with pytest.raises(ConfigError, match=r"experiment.axes.*point.*controller.stiffness must be > 0"):
    _sweep(tmp_path / "f", ["experiment.axes.controller.stiffness=[0,1e4]"])
  with pytest.raises(ConfigError, match=r"experiment.body_model must be 'mae' or 'exact'"):
    _sweep(tmp_path / "g", ["experiment.body_model=learned"])
  assert not any(tmp_path.iterdir())  # nothing written


def _fake_job(root, n, overrides, complete=True, mean=1.0):
  path = root / str(n)
  path.mkdir(parents=True)
  (path / "config.yaml").write_text("experiment: {}\n")
  (path / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
  if complete:
    rows = [{"limiter": lim, "method": m, "n": 4, "mean_deg": mean + i, "ci95_low_deg": mean + i - 0.1,
             "ci95_high_deg": mean + i + 0.1} for lim in ("off", "on")
            for i, m in enumerate(["ALL", "NONE"])]
    runs.write_csv(path / "E_table.csv", rows)
    (path / runs.COMPLETE).write_text("done\n")
  return path


def test_collect_multirun_jobs_into_one_table(tmp_path, capsys):
  """Job axes (e.g. the MAE size) as Hydra multirun jobs: one tidy table of the
  completed jobs, each once; unfinished jobs are listed, never mixed in."""
  base = ["experiment.n_teachings=4", "hydra.sweep.dir=x", "run.resume=true"]
  _fake_job(tmp_path, 0, base + ["experiment.mae.data.n_scenarios=128"], mean=2.0)
  _fake_job(tmp_path, 1, base + ["experiment.mae.data.n_scenarios=384"], mean=1.0)
  _fake_job(tmp_path, 2, base + ["experiment.mae.data.n_scenarios=1024"], complete=False)
  assert sweep.collect_main([str(tmp_path)]) == 0
  out = capsys.readouterr().out
  assert "8 rows from 2 completed job(s)" in out and str(tmp_path / "2") in out
  rows = _rows(tmp_path)
  assert len(rows) == 8 and {r["job"] for r in rows} == {"0", "1"}
  assert {float(r["experiment.mae.data.n_scenarios"]) for r in rows} == {128.0, 384.0}
  assert "experiment.n_teachings" not in rows[0]  # the same in every job: not an axis
  assert (tmp_path / "E_vs_experiment.mae.data.n_scenarios.png").is_file()
  assert sweep.collect_main([str(tmp_path / "nothing")]) == 2
