"""The regime study's table (mjx_musc.report.regime) on hand-made sweep runs with known answers.

No rollout: each job directory holds the arrays a regime sweep writes (``E.npz`` with
``deviation_deg``, ``metrics.json`` with ``body_model``, ``COMPLETE``).
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.report import regime
from mjx_musc.errors import ConfigError

METHODS = ["ALL", "W-HS", "W-H", "W-S", "NONE", "THETA"]


def _job(path: pathlib.Path, body_model: str, scale: float,
         forces: tuple[float, float] = (1.0, 2.0)) -> pathlib.Path:
  """Two points (force scale 1 and 2) × limiter off/on × 8 teachings: E_THETA = 2,
  E_NONE = D, E_ALL = scale · E_THETA exactly (off) and 0.25 · E_THETA (on); W-H is
  W-S − 0.1 on every teaching; D = 1 and 2 per point."""
  rng = np.random.default_rng(0)
  P, L, N = 2, 2, 8
  E = np.zeros((P, L, N, len(METHODS)))
  dev = np.zeros((P, L, N))
  for p in range(P):
    for li in range(L):
      theta = 2.0 + rng.uniform(-0.5, 0.5, N)
      dev[p, li] = (p + 1) * (1 + rng.uniform(-0.1, 0.1, N))
      E[p, li, :, METHODS.index("THETA")] = theta
      E[p, li, :, METHODS.index("ALL")] = (scale if li == 0 else 0.25) * theta
      E[p, li, :, METHODS.index("W-HS")] = theta
      ws = 1.5 + rng.uniform(-0.2, 0.2, N)
      E[p, li, :, METHODS.index("W-S")] = ws
      E[p, li, :, METHODS.index("W-H")] = ws - 0.1
      E[p, li, :, METHODS.index("NONE")] = dev[p, li]
  valid = np.ones((P, L, N), bool)
  valid[1, 1, 0] = False  # a left-out teaching is left out of every column
  path.mkdir(parents=True)
  runs.save_npz(path / "E.npz", {
      "E": E, "valid": valid, "deviation_deg": dev,
      "axis_names": np.asarray(["controller.stiffness", "experiment.teaching.force_scale"]),
      "point_values": np.asarray([[5e4, forces[0]], [5e4, forces[1]]]), "methods": np.asarray(METHODS),
      "limiter": np.asarray([False, True])})
  runs.write_json(path / "metrics.json", {"body_model": body_model})
  (path / "config.yaml").write_text("experiment: {}\n")
  (path / "COMPLETE").write_text("")
  return path


def test_regime_rows_have_the_known_ratios_and_flags(tmp_path):
  rows = regime.regime_rows(_job(tmp_path / "0", "exact", 0.5))
  assert len(rows) == 4
  off = [r for r in rows if r["limiter"] == "off"]
  on = [r for r in rows if r["limiter"] == "on"]
  for r in off:  # E_ALL = 0.5 E_THETA on every teaching: the interval is exactly [0.5, 0.5]
    assert r["all_theta"] == pytest.approx(0.5)
    assert (r["all_theta_lo"], r["all_theta_hi"]) == pytest.approx((0.5, 0.5))
    assert r["paper_ratio"]
  for r in on:
    assert r["all_theta_hi"] == pytest.approx(0.25) and r["paper_ratio"]
  for r in rows:  # W-H = W-S − 0.1 on every teaching
    assert r["wh_minus_ws"] == pytest.approx(-0.1)
    assert r["wh_minus_ws_hi"] == pytest.approx(-0.1) and r["paper_wh_ws"]
    assert r["body_model"] == "exact" and r["K_n_per_m"] == 5e4
  assert [r["n"] for r in rows] == [8, 8, 8, 7]
  assert rows[0]["deviation_deg"] == pytest.approx(1.0, abs=0.1)
  assert rows[2]["deviation_deg"] == pytest.approx(2.0, abs=0.2)
  # E_NONE = D: the ratio to NONE halves from force scale 1 to 2
  assert rows[2]["all_none"] == pytest.approx(rows[0]["all_none"] / 2, rel=0.15)


def test_ratio_above_the_paper_is_not_flagged(tmp_path):
  rows = regime.regime_rows(_job(tmp_path / "0", "mae: no pushes", 0.9))
  assert not any(r["paper_ratio"] for r in rows if r["limiter"] == "off")


def test_no_push_is_no_regime_of_the_paper(tmp_path):
  rows = regime.regime_rows(_job(tmp_path / "0", "exact", 0.5, forces=(0.0, 2.0)))
  assert [r["paper_ratio"] for r in rows] == [False, False, True, True]
  assert [r["paper_wh_ws"] for r in rows] == [False, False, True, True]


def test_main_joins_the_jobs_and_writes_the_table(tmp_path, capsys):
  _job(tmp_path / "0", "exact", 0.5)
  _job(tmp_path / "1", "mae: no pushes", 0.9)
  (tmp_path / "2").mkdir()
  (tmp_path / "2" / "config.yaml").write_text("experiment: {}\n")  # unfinished: left out
  (tmp_path / "3").mkdir()  # a completed comparison (an ORACLE run) kept beside the jobs
  (tmp_path / "3" / "config.yaml").write_text("experiment: {kind: comparison}\n")
  (tmp_path / "3" / "COMPLETE").write_text("")
  assert regime.main([str(tmp_path), "--resamples", "200"]) == 0
  text = (tmp_path / "regime.md").read_text()
  assert text.count("| exact |") == 4 and text.count("| mae: no pushes |") == 4
  assert (tmp_path / "regime.png").stat().st_size > 0
  assert (tmp_path / "regime.csv").read_text().splitlines()[0].startswith("job,body_model")


def test_bad_directory_is_a_one_line_error(tmp_path, capsys):
  assert regime.main([str(tmp_path / "nowhere")]) == 2
  err = capsys.readouterr().err.strip()
  assert len(err.splitlines()) == 1 and "nowhere" in err
  job = _job(tmp_path / "0", "exact", 0.5)
  (job / "E.npz").unlink()
  with pytest.raises(ConfigError, match="E.npz"):
    regime.regime_rows(job)
