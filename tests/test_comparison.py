"""The comparison experiment (the default ``mjx-musc`` job): the real run function on a
shrunken config in a temp dir, exact reruns, the statistics, and bad overrides.

Protocol shapes: 4 teachings × 2 limiter settings, 4 s = 20 keyframes, rollouts in
chunks of 5 (``experiment.batch_size=5``: every run here, also the one with the limiter
on only, goes through the same compiled rollout program); the MAE is trained on
test_mae_experiment's tiny data shapes.
"""

from __future__ import annotations

import csv
import json
import sys

import jax
import numpy as np
import pytest

from mjx_musc import cli, runs
from mjx_musc.protocol import compensation
from mjx_musc.report import ranking, stats, tables
from mjx_musc.runners import comparison
from mjx_musc.runners.comparison import ComparisonRunConfig
from mjx_musc.runners.registry import load_config, load_run_config
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
import small_configs  # tests/ is on sys.path
from small_configs import SMALL

METHODS = ["ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"]
FILES = ["config.yaml", "versions.json", "seed", "metrics.json", "E_table.csv", "E_table.md",
         "E_paired.csv",
         "E_per_teaching.csv", "teaching.npz", "reproduction.npz", "error_series_teaching.png",
         "error_series_mean.png", "E_bars.png", "teaching_joint_angles.png",
         "E_vs_deviation.png", runs.COMPLETE]


def _run(tmp_path, name, extra=()):
  cfg = load_config(SMALL + list(extra) + [f"run.dir={tmp_path / name}"])
  assert isinstance(cfg, ComparisonRunConfig)
  return comparison.run_comparison(cfg, verbose=False)


@pytest.fixture(scope="module")
def mae_run(tmp_path_factory):
  # SMALL + TINY_MAE: the notebooks' comparison, made once for both files.
  return small_configs.shared_small_results(tmp_path_factory, only=["comparison"])["comparison"]


@pytest.fixture(scope="module")
def exact_runs(tmp_path_factory):
  root = tmp_path_factory.mktemp("exact")
  return [_run(root, f"run{i}", ["experiment.body_model=exact"]) for i in range(2)]


def test_repeated_comparisons_keep_memory_flat(exact_runs, tmp_path, monkeypatch):
  """Comparisons one after another in one process (as experiments/beyond.py runs them)
  compile nothing after the first, return the freed heap after every run and keep the
  resident set flat (issue 35 item 4: a process that grew with each run failed to fork a
  child with ENOMEM). Run by the benchmark's own function (benchmarks/repeated_runs.py,
  which measures the growth: 5 runs there); the exact body model on the tests' shapes,
  whose programs ``exact_runs`` compiled."""
  import importlib.util

  from mjx_musc import runtime
  spec = importlib.util.spec_from_file_location(
      "repeated_runs", small_configs.ROOT / "benchmarks" / "repeated_runs.py")
  bench = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(bench)
  real, calls = runtime.release_host_memory, []
  monkeypatch.setattr(runtime, "release_host_memory",
                      lambda: calls.append(1) or real())
  recs = bench.repeated_runs(4, SMALL + ["experiment.body_model=exact"], work_dir=tmp_path)
  assert recs[3]["live_executables"] == recs[0]["live_executables"], recs
  assert len(calls) == 4  # once after every run: what removed the growth
  # Without that call the C rollouts' freed heap stays with the process: +23 MiB over two
  # runs (2-core CPU, 2026-12-22), with it +1.5 — but a single run's change scatters by
  # ±12 MiB (+0.4 then +12.4 on a clean clone the same day, the peak flat), so this bound
  # only catches gross growth; the benchmark measures the rest.
  grown = recs[3]["rss_mb"] - recs[0]["rss_mb"]
  assert grown <= 48.0, (grown, recs)


def _table(path):
  with open(path / "E_table.csv") as f:
    return list(csv.DictReader(f))


def test_the_run_renders_one_teaching(mae_run):
  """The shared small run's video (64 × 48 per panel): original | teaching | ALL with a
  caption; real frames where an OpenGL backend exists (``.ci/run`` installs
  OSMesa), else the reason, naming what to install."""
  m = json.loads((mae_run / "metrics.json").read_text())["video"]
  if not m["rendered"]:
    assert "libosmesa6" in m["message"] or "MUJOCO_GL" in m["message"], m
    pytest.skip(f"no OpenGL backend here: {m['message']}")
  assert m["panels"] == ["original", "teaching", "ALL"]
  assert m["gl_backend"] in ("egl", "osmesa", "glfw") and m["gl_backend"] in m["message"]
  assert m["fps"] >= 24 and m["frames"] == 4 * m["fps"] + 1  # 4 s from rest, both ends
  import imageio.v2 as imageio

  frames = np.stack(imageio.mimread(mae_run / "video" / "video.mp4"))
  assert frames.shape[0] == m["frames"] and frames.shape[2] == 3 * 64
  body = frames[:, frames.shape[1] - 48:]  # below the caption
  assert body.std() > 5  # not blank
  teach = body[:, :, 64:128].astype(float)  # the teaching's panel: the arm moves
  assert np.abs(teach[-1] - teach[0]).mean() > 1.0
  caption = frames[0, :frames.shape[1] - 48].astype(float)
  assert caption.mean() > 200 and caption.std() > 5  # dark text on white


def test_mae_run_writes_everything(mae_run):
  path = mae_run
  for name in FILES + ["checkpoint/mae.json", "loss_curves.csv", "data_train.npz"]:
    assert (path / name).is_file(), name
  assert not (path / runs.FAILED).exists()
  for png in path.glob("*.png"):
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  rows = _table(path)
  assert [(r["limiter"], r["method"]) for r in rows] == [
      (lim, m) for lim in ("off", "on") for m in METHODS]
  for r in rows:
    lo, mean, hi = (float(r[k]) for k in ("ci95_low_deg", "mean_deg", "ci95_high_deg"))
    assert int(r["n"]) == 4 and lo <= mean <= hi and np.isfinite(mean)
    assert np.isfinite(float(r["median_deg"]))
    for ref in ("NONE", "THETA"):  # the point ratio inside its paired bootstrap CI
      rlo, ratio, rhi = (float(r[k]) for k in (f"ratio_{ref.lower()}_lo", f"ratio_to_{ref}",
                                               f"ratio_{ref.lower()}_hi"))
      assert rlo <= ratio <= rhi, (r["method"], ref, rlo, ratio, rhi)
      if r["method"] == ref:
        assert rlo == rhi == 1.0
  md = (path / "E_table.md").read_text()
  table = [ln for ln in md.splitlines() if ln.startswith("|")]
  assert md.startswith("| limiter | method |") and len(table) == 2 + len(rows)
  assert "median °" in md and "/NONE [95% CI]" in md
  with open(path / "E_per_teaching.csv") as f:
    per = list(csv.DictReader(f))
  assert len(per) == 2 * 4 * len(METHODS)
  with np.load(path / "teaching.npz", allow_pickle=False) as z:
    D = tables.deviation_deg(z["teaching_theta"], z["original_theta"])  # (L, N)
  assert D.shape == (2, 4) and (D > 0).all()
  for r in per:
    li = ["off", "on"].index(r["limiter"])
    assert float(r["deviation_deg"]) == pytest.approx(D[li, int(r["teaching"])], rel=1e-5)
  with np.load(path / "reproduction.npz", allow_pickle=False) as z:
    assert z["theta_rep"].shape == (2, 4, len(METHODS), 20, 5)
    assert z["E"].shape == (2, 4, len(METHODS))
    # The table is the per-teaching E's mean.
    np.testing.assert_allclose(z["E"][0, :, 0].mean(), float(rows[0]["mean_deg"]), rtol=1e-5)
    np.testing.assert_allclose(float(per[0]["E_deg"]), z["E"][0, 0, 0], rtol=1e-5)  # CSV digits
  with np.load(path / "teaching.npz", allow_pickle=False) as z:
    assert z["teaching_theta"].shape == (2, 4, 20, 5) and z["f_ref"].shape == (20, 15)
  metrics = json.loads((path / "metrics.json").read_text())
  assert metrics["excluded_teachings"] == []
  assert set(metrics["ranking"]) == {"off", "on"}
  fits = metrics["deviation_fit"]  # E = a + b·D per limiter setting and method
  assert set(fits) == {"off", "on"} and set(fits["off"]) == set(METHODS)
  for label in ("off", "on"):
    for m in METHODS:
      f = fits[label][m]
      assert f["n"] == 4 and set(f) == {"a", "a_ci95", "b", "b_ci95", "n", "r2"}
      assert f["b_ci95"][0] <= f["b"] <= f["b_ci95"][1] and 0 <= f["r2"] <= 1
  assert metrics["mae"]["training"]["epochs"] == 4
  assert isinstance(load_run_config(path), ComparisonRunConfig)


def test_loads_a_trained_checkpoint(mae_run, tmp_path):
  # The tiny MAE fails the physics check (TINY_MAE): its checkpoint warns too.
  path = _run(tmp_path, "again", [f"experiment.mae.checkpoint={mae_run / 'checkpoint'}",
                                  "experiment.methods=[ALL,THETA]", "experiment.limiter=[true]",
                                  "run.physics_check=warn"])
  assert not (path / "checkpoint").exists()
  rows = _table(path)
  assert [(r["limiter"], r["method"]) for r in rows] == [("on", "ALL"), ("on", "THETA")]
  metrics = json.loads((path / "metrics.json").read_text())
  assert metrics["mae"]["checkpoint"].endswith("checkpoint")


def test_same_seed_same_table(exact_runs):
  """The same config and seed give the same E table and arrays, bit for bit (CPU)."""
  a, b = exact_runs
  assert (a / "E_table.csv").read_bytes() == (b / "E_table.csv").read_bytes()
  assert (a / "E_per_teaching.csv").read_bytes() == (b / "E_per_teaching.csv").read_bytes()
  with np.load(a / "reproduction.npz") as za, np.load(b / "reproduction.npz") as zb:
    np.testing.assert_array_equal(za["theta_rep"], zb["theta_rep"])


def test_other_seed_other_teachings(exact_runs, tmp_path):
  path = _run(tmp_path, "seed1", ["experiment.body_model=exact", "experiment.seed=1",
                                  "experiment.methods=[ALL,NONE]"])
  a = {(r["limiter"], r["method"]): r["mean_deg"] for r in _table(exact_runs[0])}
  b = {(r["limiter"], r["method"]): r["mean_deg"] for r in _table(path)}
  assert a[("off", "NONE")] != b[("off", "NONE")]


def test_nonfinite_teaching_left_out_and_named(tmp_path, monkeypatch):
  """A NaN in one teaching's reproduction: that teaching leaves every method's statistics
  (paired), is named in metrics.json, and the run still completes; when every teaching
  of a limiter setting is non-finite the run fails (FAILED, no COMPLETE)."""
  real, first = comparison.teaching.teach_and_reproduce, []

  def poisoned(*args, which=(1,), **kw):
    if not first:  # both runs below have the same config and seed: simulate once
      first.append(real(*args, **kw))
    res = first[0]
    theta_rep = res.theta_rep.copy()
    theta_rep[0, list(which), 2] = np.nan  # limiter off, method W-ES
    error = comparison.compensation.reproduction_error(
        res.teaching["theta"][:, :, None], theta_rep)
    return res.replace(theta_rep=theta_rep, error=jax.tree.map(np.asarray, error))

  monkeypatch.setattr(comparison.teaching, "teach_and_reproduce", poisoned)
  path = _run(tmp_path, "nan", ["experiment.body_model=exact"])
  metrics = json.loads((path / "metrics.json").read_text())
  assert metrics["excluded_teachings"] == [
      {"teaching": 1, "teaching_rollout": False, "reproductions": ["W-ES"], "limiter": "off"}]
  rows = _table(path)
  assert {int(r["n"]) for r in rows if r["limiter"] == "off"} == {3}
  assert {int(r["n"]) for r in rows if r["limiter"] == "on"} == {4}
  assert all(np.isfinite(float(r["mean_deg"])) for r in rows)

  monkeypatch.setattr(comparison.teaching, "teach_and_reproduce",
                      lambda *a, **k: poisoned(*a, which=(0, 1, 2, 3), **k))
  with pytest.raises(NonFiniteRolloutError, match="limiter off"):
    _run(tmp_path, "allnan", ["experiment.body_model=exact"])
  assert (tmp_path / "allnan" / runs.FAILED).is_file()
  assert not (tmp_path / "allnan" / runs.COMPLETE).exists()


def test_mean_ci_is_the_student_t_interval():
  x = np.array([1.0, 2.0, 3.0, 4.0])
  m, sd, lo, hi = stats.mean_ci(x)
  assert m == 2.5 and sd == pytest.approx(np.std(x, ddof=1))
  half = 3.182446305284263 * sd / 2.0  # t_{0.975, 3}
  assert lo == pytest.approx(m - half) and hi == pytest.approx(m + half)
  assert np.isnan(stats.mean_ci(np.array([2.0]))[2:]).all()


def test_paired_ratio_ci_known_answers():
  rng = np.random.default_rng(3)
  ref = rng.uniform(1.0, 3.0, 20)
  # E_m = c·E_ref on every teaching: every resample's ratio is c.
  lo, hi = stats.paired_ratio_ci(0.7 * ref, ref)
  assert lo == pytest.approx(0.7, rel=1e-12) and hi == pytest.approx(0.7, rel=1e-12)
  assert stats.paired_ratio_ci(ref, ref) == (1.0, 1.0)  # a method against itself
  # Against a brute-force loop over the same seed's index matrix.
  other = ref * rng.uniform(0.5, 1.5, 20)
  idx = np.random.default_rng(7).integers(0, 20, size=(2000, 20))
  loop = [np.mean(other[i]) / np.mean(ref[i]) for i in idx]
  want = np.percentile(loop, [2.5, 97.5])
  got = stats.paired_ratio_ci(other, ref, n_resamples=2000, seed=7)
  np.testing.assert_allclose(got, want, rtol=1e-12)
  assert stats.paired_ratio_ci(other, ref, seed=7) == got  # deterministic for a seed
  assert stats.paired_ratio_ci(other, ref, seed=8) != got
  assert got[0] < other.mean() / ref.mean() < got[1]
  # Several methods at once: the same resampled teachings, column by column.
  lo, hi = stats.paired_ratio_ci(np.c_[other, ref, 2 * ref], ref, seed=7)
  np.testing.assert_allclose(lo, [got[0], 1.0, 2.0], rtol=1e-12)
  np.testing.assert_allclose(hi, [got[1], 1.0, 2.0], rtol=1e-12)
  # Undefined: one teaching, or a resample with a zero reference mean.
  assert np.isnan(stats.paired_ratio_ci(ref[:1], ref[:1])).all()
  assert np.isnan(stats.paired_ratio_ci(ref[:3], np.array([0.0, 0.0, 1.0]))).all()



def test_bootstrap_sums_and_every_reference_at_once():
  """The count-matrix bootstrap: the sums of a gather over the same seed's draws, and one
  set of resamples for several references = paired_ratio_ci per reference."""
  rng = np.random.default_rng(5)
  X = rng.uniform(0.5, 3.0, (30, 4))
  X[:, 3] = X[:, 1]  # a method with the same values as another
  idx = np.random.default_rng(2).integers(0, 30, size=(500, 30))
  sums = stats.bootstrap_sums(X, n_resamples=500, seed=2)
  np.testing.assert_allclose(sums, np.stack([X[i].sum(0) for i in idx]), rtol=1e-13)
  assert np.array_equal(sums[:, 3], sums[:, 1])  # equal columns: bitwise-equal sums
  cis = stats.paired_ratio_cis(X, [1, 2], n_resamples=500, seed=2)
  for r in (1, 2):
    lo, hi = stats.paired_ratio_ci(X, X[:, r], n_resamples=500, seed=2)
    np.testing.assert_array_equal(cis[r][0], lo)
    np.testing.assert_array_equal(cis[r][1], hi)
  assert cis[1][0][1] == cis[1][1][1] == cis[1][0][3] == 1.0  # itself and its twin
  bad = X.copy()
  bad[0, 0] = np.nan
  assert np.isnan(stats.paired_ratio_cis(bad, [1])[1][0]).all()

def test_linear_fit_is_ols_with_t_intervals():
  x = np.arange(6.0)
  f = stats.linear_fit(x, 2.0 + 0.5 * x)
  assert f["a"] == pytest.approx(2.0) and f["b"] == pytest.approx(0.5) and f["r2"] == 1.0
  assert f["b_ci95"] == pytest.approx([0.5, 0.5]) and f["n"] == 6
  y = 1.0 + 2.0 * x + np.array([0.3, -0.2, 0.1, -0.4, 0.2, 0.0])
  f = stats.linear_fit(x, y)
  b, a = np.polyfit(x, y, 1)
  assert f["a"] == pytest.approx(a) and f["b"] == pytest.approx(b)
  se_b = np.sqrt(np.sum((y - a - b * x) ** 2) / 4 / np.sum((x - x.mean()) ** 2))
  half = 2.7764451051977987 * se_b  # t_{0.975, 4}
  assert f["b_ci95"] == pytest.approx([b - half, b + half])
  assert np.isnan(stats.linear_fit(x[:2], y[:2])["b_ci95"]).all()  # two points: no CI
  assert np.isnan(stats.linear_fit(np.ones(4), y[:4])["b"])  # constant D: no slope


def test_e_table_ratio_cis_on_a_hand_made_table():
  ref = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
  E = np.stack([0.5 * ref, ref, 2.0 * ref], -1)[None]  # (L=1, N=5, M=3)
  rows = tables.e_table(E, ["ALL", "NONE", "THETA"], [True], np.ones((1, 5), bool))
  by = {r["method"]: r for r in rows}
  for m, c in (("ALL", 0.5), ("NONE", 1.0), ("THETA", 2.0)):
    r = by[m]
    assert r["ratio_to_NONE"] == pytest.approx(c) and r["median_deg"] == pytest.approx(3 * c)
    assert r["ratio_none_lo"] == pytest.approx(c) and r["ratio_none_hi"] == pytest.approx(c)
    assert r["ratio_theta_lo"] == pytest.approx(c / 2) == r["ratio_theta_hi"]
  assert by["NONE"]["ratio_none_lo"] == by["NONE"]["ratio_none_hi"] == 1.0
  text = tables.format_table(rows)
  assert "0.50 [0.50, 0.50]" in text and "median" in text.splitlines()[0]


def test_rankings_tie_pairs_the_paired_ci_does_not_separate():
  rng = np.random.default_rng(0)
  base = rng.uniform(2.0, 4.0, 12)
  noise = rng.normal(0.0, 0.3, 12)
  # W-H − ALL: paired differences of mean ≈ 0.02 with spread 0.3 (CI includes 0);
  # W-S − W-H: +1 on every teaching with little spread (separated).
  E = np.stack([base, base + 0.02 + noise - noise.mean(), base + 1.0 + 0.01 * noise,
                base + 2.0], -1)[None]
  names = ["ALL", "W-H", "W-S", "NONE"]
  valid = np.ones((1, 12), bool)
  d = E[0, :, 1] - E[0, :, 0]
  assert stats.mean_ci(d)[2] < 0 < stats.mean_ci(d)[3]
  rows = tables.e_table(E, names, [False], valid)
  assert [r["rank"] for r in rows] == [1, 1, 3, 4]
  assert tables.ranking(rows, "off") == "ALL ≈ W-H > W-S > NONE"
  # The same means with teachings that vary together: now separated.
  E2 = np.stack([base, base + 0.02, base + 1.0, base + 2.0], -1)[None]
  assert tables.ranking(tables.e_table(E2, names, [False], valid), "off") == (
      "ALL > W-H > W-S > NONE")
  # A tie is read only between neighbours in the order of means.
  assert ranking.tie_ranks({"a": 1.0, "b": 2.0, "c": 3.0},
                              indistinct={frozenset({"a", "c"})}) == {"a": 1, "b": 2, "c": 3}


def test_rankings_mark_ties():
  # Same mean to the printed precision (1.0004 vs 1.0001), and two methods that differ only
  # in a term that is zero everywhere: identical commands, tied even where rounding in
  # another batch position moved their means apart.
  E = np.array([[[1.0004, 1.0001, 2.0, 2.01, 3.0]] * 2])  # (L=1, N=2, M=5)
  names = ["ALL", "W-HS", "W-ES", "W-S", "NONE"]
  methods = compensation.get_methods(names)
  zeros = np.zeros((1, 2, 3, 4))
  terms = compensation.CompensationTerms(delta_l_e=zeros, delta_l_h=zeros + 1e-4,
                                         delta_l_s=zeros + 2e-4, theta_est=zeros[..., :2])
  valid = np.ones((1, 2), bool)
  identical = comparison.identical_commands(methods, terms, valid)
  assert identical == [{frozenset({"ALL", "W-HS"}), frozenset({"W-ES", "W-S"})}]
  # The -O twins: identical among themselves as their paper counterparts are, never to them.
  twins = compensation.get_methods(names[:2] + ["ALL-O", "W-HS-O"])
  assert comparison.identical_commands(twins, terms, valid) == [
      {frozenset({"ALL", "W-HS"}), frozenset({"ALL-O", "W-HS-O"})}]
  rows = tables.e_table(E, names, [False], valid, identical=identical)
  assert [r["rank"] for r in rows] == [1, 1, 3, 3, 5]
  assert tables.ranking(rows, "off") == "W-HS ≈ ALL > W-ES ≈ W-S > NONE"
  # Without the command pairs, only the printed means decide (the teachings are equal, so
  # every paired difference is constant and its CI excludes 0).
  rows = tables.e_table(E, names, [False], valid)
  assert tables.ranking(rows, "off") == "W-HS ≈ ALL > W-ES > W-S > NONE"
  # Identical commands tie even with another method between them (rounding): one group,
  # ranked by its best member.
  ranks = ranking.tie_ranks({"ALL": 1.0, "W-HE": 1.2, "W-HS": 1.4, "NONE": 2.0},
                               {frozenset({"ALL", "W-HS"})})
  assert ranks == {"ALL": 1, "W-HS": 1, "W-HE": 3, "NONE": 4}
  rows = [{"limiter": "off", "method": m, "mean_deg": v, "rank": ranks[m]}
          for m, v in {"ALL": 1.0, "W-HE": 1.2, "W-HS": 1.4, "NONE": 2.0}.items()]
  assert tables.ranking(rows, "off") == "ALL ≈ W-HS > W-HE > NONE"
  # Print-equal chains are one group; NaN ranks last.
  assert ranking.tie_ranks({"a": 1.0001, "b": 1.0003, "c": 1.0004, "d": float("nan")}) == {
      "a": 1, "b": 1, "c": 1, "d": 4}
  # A term that is nonzero on a kept teaching separates them; one on a dropped one does not.
  terms = terms.replace(delta_l_e=zeros.copy())
  terms.delta_l_e[0, 1, 0, 0] = 1e-6
  assert comparison.identical_commands(methods, terms, valid) == [set()]
  assert comparison.identical_commands(methods, terms, np.array([[True, False]])) == identical


def test_e_table_ranks_and_ratios_and_leaves_out_nonfinite():
  E = np.array([[[1.0, 2.0, 4.0], [1.0, 2.0, 4.0], [np.nan, 2.0, 4.0]]])  # (L=1, N=3, M=3)
  valid = np.array([[True, True, False]])
  rows = tables.e_table(E, ["ALL", "NONE", "THETA"], [False], valid)
  by = {r["method"]: r for r in rows}
  assert [by[m]["rank"] for m in ("ALL", "NONE", "THETA")] == [1, 2, 3]
  assert all(r["n"] == 2 for r in rows) and by["ALL"]["mean_deg"] == 1.0
  assert by["ALL"]["ratio_to_NONE"] == 0.5 and by["ALL"]["ratio_to_THETA"] == 0.25
  assert tables.ranking(rows, "off") == "ALL > NONE > THETA"
  text = tables.format_table(rows)
  assert text.splitlines()[0].startswith("limiter") and "ALL" in text
  paired = {r["method"]: r for r in tables.paired_table(E, ["ALL", "NONE", "THETA"],
                                                            [False], valid)}
  assert set(paired) == {"NONE", "THETA"} and paired["NONE"]["mean_diff_deg"] == 1.0
  assert paired["THETA"]["reference_better_fraction"] == 1.0 and paired["NONE"]["n"] == 2


@pytest.mark.parametrize("override, field", [
    ("experiment.methods=[ALL,W-XX]", "experiment.methods"),
    ("experiment.n_teachings=0", "experiment.n_teachings"),
    ("experiment.n_teachings=-3", "experiment.n_teachings"),
    ("experiment.n_teachingz=3", "experiment.n_teachingz"),
    ("experiment.mae.checkpoint=/no/such/checkpoint", "experiment.mae.checkpoint"),
    ("experiment.excluded_muscles=[bicepz]", "experiment.excluded_muscles"),
    ("experiment.motion.waypoints=[[0.5,0.5]]", "motion.waypoints"),
    ("realism.sensor_bias=-1", "realism.sensor_bias"),
    ("realism.elastic_degradation=-0.1", "realism.elastic_degradation"),
    ("+realism.tendon_friction_overrides.bicepz=20", "realism.tendon_friction_overrides.bicepz"),
])
def test_cli_bad_overrides(override, field, tmp_path, monkeypatch, capsys):
  """A clear message naming the field, exit status 2, and no complete-looking run."""
  monkeypatch.chdir(tmp_path)
  monkeypatch.setattr(sys, "argv", ["mjx-musc", override, "run.jax_cache_dir=null",
                                    "hydra/job_logging=none", "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == 2
  err = capsys.readouterr().err
  assert field in err and "Traceback" not in err
  assert not list(tmp_path.rglob(runs.COMPLETE))
  assert not list(tmp_path.rglob("config.yaml"))  # nothing that looks like a run


def test_config_errors_before_any_directory(tmp_path):
  with pytest.raises(ConfigError, match="experiment.body_model"):
    load_config(["experiment.body_model=perfect"])
  with pytest.raises(ConfigError, match="experiment.limiter"):
    load_config(["experiment.limiter=[true,true]"])
  with pytest.raises(ConfigError, match="experiment.plot_teaching"):
    load_config(["experiment.n_teachings=2", "experiment.plot_teaching=2"])
  # The -O methods need the measured original, which the demonstrations stage does not
  # keep; the comparison takes them, and the ORACLE starts from them too (it recomputes
  # every method's commands from the teachings' data and originals).
  load_config(["experiment.methods=[ALL,ALL-O,NONE]"])
  load_config(["experiment.methods=[ALL,ALL-O,ALL-T]", "experiment.oracle.enabled=true"])
  with pytest.raises(ConfigError, match=r"experiment.demonstrations.methods: \['W-H-O'\]"):
    load_config(["experiment.demonstrations.enabled=true", "experiment.demonstrations.methods=[W-H-O]"])
