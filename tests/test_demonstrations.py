"""Multi-demonstration reproduction (mjx_musc.protocol.demonstrations): the jittered pushes, the
averaged terms, and one comparison run with the stage on.

The comparison run is test_comparison's small protocol (4 s = 20 keyframes, 4 teachings,
rollouts in chunks of 5, the exact body model) with the limiter off only; 2 corrections
taught twice each, combined for D = 1, 2.
"""

from __future__ import annotations

import csv
import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.model import scenarios
from mjx_musc.protocol import compensation, demonstrations
from mjx_musc.runners import comparison
from mjx_musc.sim import human
from mjx_musc.runners.comparison import ComparisonRunConfig
from mjx_musc.runners.registry import load_config
from mjx_musc.errors import ConfigError
from small_configs import SMALL  # tests/ is on sys.path

DEMOS = ["experiment.body_model=exact", "experiment.limiter=[false]",
         "experiment.methods=[ALL,NONE]", "experiment.demonstrations.enabled=true",
         "experiment.demonstrations.n_corrections=2", "experiment.demonstrations.counts=[1,2]",
         "experiment.demonstrations.methods=[ALL,NONE]"]
HORIZON, N_KF, N_JOINTS = 4.0, 20, 5
PNG = b"\x89PNG\r\n\x1a\n"
JITTER = dict(force_jitter=0.15, direction_jitter_deg=10.0, timing_jitter=0.1)


def _pushes(n: int, seed: int = 0, n_pushes: int = 2) -> human.PushProfile:
  return scenarios.sample_pushes(jax.random.split(jax.random.PRNGKey(seed), n), HORIZON, 30.0,
                                 n_pushes=n_pushes, duration=(1.0, 3.0), bandwidth=1.0)


def _rows(tree, rows):
  return jax.tree.map(lambda x: np.asarray(x)[rows], tree)


def _assert_same(a, b):
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
    np.testing.assert_array_equal(x, y)


# ---------------------------------------------------------------------------- jitter


def test_zero_jitter_repeats_the_pushes():
  pushes = _pushes(3)
  d = demonstrations.jitter_pushes(pushes, jax.random.PRNGKey(1), 4, horizon=HORIZON,
                                   force_jitter=0.0, direction_jitter_deg=0.0,
                                   timing_jitter=0.0)
  assert jax.tree.map(np.shape, d) == jax.tree.map(
      lambda x: (12,) + np.shape(x)[1:], pushes)
  for c in range(3):
    for j in range(4):
      row = c * 4 + j  # correction-major
      np.testing.assert_allclose(d.start[row], pushes.start[c], atol=1e-6)
      np.testing.assert_allclose(d.mean_force[row], pushes.mean_force[c], rtol=1e-5,
                                 atol=1e-5)
      np.testing.assert_allclose(d.wobble_amplitude[row], pushes.wobble_amplitude[c],
                                 rtol=1e-6)
      np.testing.assert_array_equal(d.duration[row], pushes.duration[c])
      np.testing.assert_array_equal(d.wobble_frequency[row], pushes.wobble_frequency[c])
      np.testing.assert_allclose(d.max_force[row], pushes.max_force[c], rtol=1e-6)
  phase = np.asarray(d.wobble_phase)  # drawn anew, in [0, 2π)
  assert (phase >= 0).all() and (phase < 2 * np.pi).all()
  assert not np.allclose(phase[0], phase[1])


def test_demonstrations_are_nested_in_n_demos_and_corrections():
  key = jax.random.PRNGKey(7)
  pushes = _pushes(3)
  jit = lambda p, n: demonstrations.jitter_pushes(p, key, n, horizon=HORIZON, **JITTER)
  d4_c3 = jit(pushes, 4)
  d2_c3 = jit(pushes, 2)
  d4_c2 = jit(_rows(pushes, slice(0, 2)), 4)
  d2_c2 = jit(_rows(pushes, slice(0, 2)), 2)
  for c in range(3):
    # Demonstration j of correction c: the same with 2 or 4 demonstrations…
    _assert_same(_rows(d2_c3, slice(2 * c, 2 * c + 2)), _rows(d4_c3, slice(4 * c, 4 * c + 2)))
  for c in range(2):
    # …and with 2 or 3 corrections.
    _assert_same(_rows(d4_c2, slice(4 * c, 4 * c + 4)), _rows(d4_c3, slice(4 * c, 4 * c + 4)))
    _assert_same(_rows(d2_c2, slice(2 * c, 2 * c + 2)), _rows(d2_c3, slice(2 * c, 2 * c + 2)))
  # The demonstrations differ from each other and from the push.
  f = np.asarray(d4_c3.mean_force)
  assert not np.allclose(f[0], f[1]) and not np.allclose(f[0], np.asarray(pushes.mean_force)[0])
  other = demonstrations.jitter_pushes(pushes, jax.random.PRNGKey(8), 4, horizon=HORIZON,
                                       **JITTER)
  assert not np.allclose(np.asarray(other.mean_force), f)


def test_jitter_has_the_configured_spread():
  n = 2000
  push = jax.tree.map(lambda x: x[None], human.constant_push(jnp.array([10.0, 0.0, 0.0]), 5.0,
                                                             2.0, n_wobble=2))
  d = demonstrations.jitter_pushes(push, jax.random.PRNGKey(3), n, horizon=20.0,
                                   force_jitter=0.15, direction_jitter_deg=10.0,
                                   timing_jitter=0.3)
  f = np.asarray(d.mean_force)[:, 0]  # (n, 3)
  ratio = np.linalg.norm(f, axis=-1) / 10.0
  assert abs(ratio.mean() - 1.0) < 0.02
  assert 0.8 * 0.15 < ratio.std() < 1.2 * 0.15
  # Direction: two tangential components of sd σ_dir each → RMS angle √2 σ_dir.
  cos = np.clip(f[:, 0] / np.linalg.norm(f, axis=-1), -1.0, 1.0)
  rms = np.sqrt(np.mean(np.degrees(np.arccos(cos)) ** 2))
  assert 0.8 * np.sqrt(2) * 10.0 < rms < 1.2 * np.sqrt(2) * 10.0
  start = np.asarray(d.start)[:, 0]  # far from the bounds: unclipped
  assert abs(start.mean() - 5.0) < 0.05 and 0.8 * 0.3 < start.std() < 1.2 * 0.3
  # The norm limit grows with a demonstration's scale: its mean force is never clipped.
  assert (np.asarray(d.max_force) >= np.linalg.norm(f, axis=-1) - 1e-4).all()
  assert (np.asarray(d.max_force) >= np.asarray(push.max_force)).all()


def test_starts_stay_inside_the_motion():
  pushes = _pushes(8, seed=2)
  d = demonstrations.jitter_pushes(pushes, jax.random.PRNGKey(4), 50, horizon=HORIZON,
                                   force_jitter=0.15, direction_jitter_deg=10.0,
                                   timing_jitter=2.0)  # large: the clip is active
  start, dur = np.asarray(d.start), np.asarray(d.duration)
  assert (start >= 0.0).all() and (start <= HORIZON - dur + 1e-6).all()
  assert (start == 0.0).any() and np.isclose(start, HORIZON - dur, atol=1e-6).any()


# ----------------------------------------------------------------------- combination


def test_combine_terms_averages_the_first_demonstrations():
  rng = np.random.default_rng(0)
  c, d_max, t, n, nj = 2, 4, 3, 6, 5
  leaf = lambda *s: jnp.asarray(rng.normal(size=s).astype(np.float32))
  terms = compensation.CompensationTerms(
      delta_l_e=leaf(c, d_max, t, n), delta_l_h=leaf(c, d_max, t, n),
      delta_l_s=leaf(c, d_max, t, n), theta_est=leaf(c, d_max, t, nj))
  counts = [1, 2, 4]
  out = demonstrations.combine_terms(terms, counts)
  assert out.delta_l_h.shape == (3, c, t, n) and out.theta_est.shape == (3, c, t, nj)
  for name in ("delta_l_e", "delta_l_h", "delta_l_s", "theta_est"):
    x, y = np.asarray(getattr(terms, name)), np.asarray(getattr(out, name))
    np.testing.assert_array_equal(y[0], x[:, 0])  # D = 1: the first demonstration itself
    for q, dd in enumerate(counts):
      np.testing.assert_allclose(y[q], x[:, :dd].mean(axis=1), rtol=1e-6, atol=1e-7)
  np.testing.assert_allclose(np.asarray(demonstrations.combine_terms(terms, [3]).delta_l_s)[0],
                             np.asarray(terms.delta_l_s)[:, :3].mean(1), rtol=1e-6, atol=1e-7)


# --------------------------------------------------------------------- comparison run


@pytest.fixture(scope="module")
def demos_run(tmp_path_factory):
  cfg = load_config(SMALL + DEMOS + [f"run.dir={tmp_path_factory.mktemp('demos') / 'run'}"])
  assert isinstance(cfg, ComparisonRunConfig) and cfg.experiment.demonstrations.enabled
  return comparison.run_comparison(cfg, verbose=False)


def _csv(path):
  with open(path) as f:
    return list(csv.DictReader(f))


def test_run_writes_the_demonstration_files(demos_run):
  path = demos_run
  for name in ("demonstrations.csv", "demonstrations_paired.csv", "demonstrations.npz",
               "demonstrations.png", runs.COMPLETE):
    assert (path / name).is_file(), name
  assert not (path / runs.FAILED).exists()
  assert (path / "demonstrations.png").read_bytes()[:8] == PNG
  rows = _csv(path / "demonstrations.csv")
  assert [(int(r["demonstrations"]), r["method"]) for r in rows] == [
      (d, m) for d in (1, 2) for m in ("ALL", "NONE")]
  for r in rows:
    lo, mean, hi = (float(r[k]) for k in ("ci95_low_deg", "mean_deg", "ci95_high_deg"))
    assert int(r["n"]) == 2 and np.isfinite(mean) and mean > 0 and lo <= mean <= hi
  paired = _csv(path / "demonstrations_paired.csv")
  assert [(int(r["demonstrations"]), r["method"], int(r["reference_demonstrations"]))
          for r in paired] == [(2, "ALL", 1), (2, "NONE", 1)]

  z = runs.load_npz(path / "demonstrations.npz")
  assert list(z["counts"]) == [1, 2] and list(z["methods"]) == ["ALL", "NONE"]
  assert z["E"].shape == (2, 2, 2) and np.isfinite(z["E"]).all() and z["valid"].all()
  assert z["theta_target"].shape == (2, N_KF, N_JOINTS)
  assert z["theta_demo"].shape == (2, 2, N_KF, N_JOINTS)
  assert z["theta_rep"].shape == (2, 2, 2, N_KF, N_JOINTS)
  assert z["E_series"].shape == (2, 2, 2, N_KF)
  # The table is the mean over corrections of the per-correction E.
  np.testing.assert_allclose([float(r["mean_deg"]) for r in rows],
                             z["E"].mean(axis=1).ravel(), rtol=1e-5)
  np.testing.assert_allclose([float(r["mean_diff_deg"]) for r in paired],
                             (z["E"][1] - z["E"][0]).mean(axis=0), rtol=1e-4, atol=1e-6)
  # E is measured against the intended correction, which the jittered demonstrations
  # miss: each one strays from it, and is a different motion from the others.
  dev = z["demo_deviation"]
  assert dev.shape == (2, 2) and np.isfinite(dev).all() and (dev > 0).all()
  err = compensation.reproduction_error(z["theta_target"][None, :, None], z["theta_rep"]).E
  np.testing.assert_allclose(err, z["E"], rtol=1e-5, atol=1e-6)
  assert not np.allclose(z["theta_demo"][:, 0], z["theta_demo"][:, 1])
  # The intended correction is the teaching of the run's own push (limiter off), up to its
  # own draw of the load-cell noise: far closer to it than any jittered demonstration.
  teach = runs.load_npz(path / "teaching.npz")["teaching_theta"]  # (L, N, T, nj)
  gap = compensation.reproduction_error(teach[0, :2], z["theta_target"]).E  # (C,) deg
  assert (gap < 0.2 * dev.min(axis=1)).all(), (gap, dev)


def test_reproductions_are_paired_across_demonstration_counts(demos_run):
  """NONE sends ``l_ref`` whatever the demonstrations: with the reproduction noise of a
  correction shared by every D (as every method shares it), its E cannot depend on D."""
  z = runs.load_npz(demos_run / "demonstrations.npz")
  none = list(z["methods"]).index("NONE")
  # Equal up to float rounding, which a reproduction amplifies (0.03° seen on other rows
  # of one batch); unpaired noise moved it by ~0.4°.
  np.testing.assert_allclose(z["E"][1, :, none], z["E"][0, :, none], atol=0.05)


def test_metrics_summarise_the_demonstrations(demos_run):
  m = json.loads((demos_run / "metrics.json").read_text())
  d = m["demonstrations"]
  assert d["n_corrections"] == 2 and d["counts"] == [1, 2] and d["limiter"] is False
  assert d["excluded_corrections"] == []
  assert set(d["seconds"]) == {"teaching", "compensation", "reproduction"}
  assert d["demonstration_deviation_mean_deg"] > 0
  assert len(d["table"]) == 4 and len(d["paired_vs_first"]) == 2
  assert "demos" in m["stage_s"]


# ----------------------------------------------------------------------- bad configs


@pytest.mark.parametrize("override, field", [
    ("experiment.demonstrations.counts=[2,1]", "experiment.demonstrations.counts"),
    ("experiment.demonstrations.counts=[0]", "experiment.demonstrations.counts"),
    ("experiment.demonstrations.counts=[1,1]", "experiment.demonstrations.counts"),
    ("experiment.demonstrations.counts=[]", "experiment.demonstrations.counts"),
    ("experiment.demonstrations.n_corrections=0", "experiment.demonstrations.n_corrections"),
    ("experiment.demonstrations.n_corrections=5", "experiment.demonstrations.n_corrections"),
    ("experiment.demonstrations.methods=[FOO]", "experiment.demonstrations.methods"),
    ("experiment.demonstrations.force_jitter=-0.1", "experiment.demonstrations.force_jitter"),
    ("experiment.demonstrations.timing_jitter=-1", "experiment.demonstrations.timing_jitter"),
])
def test_bad_demonstrations_config_names_the_field(override, field):
  with pytest.raises(ConfigError, match=re.escape(field)):
    load_config(SMALL + ["experiment.demonstrations.enabled=true",
                         "experiment.demonstrations.n_corrections=2", override])


def test_disabled_demonstrations_are_not_checked():
  cfg = load_config(SMALL + ["experiment.demonstrations.counts=[2,1]"])
  assert not cfg.experiment.demonstrations.enabled
