"""MAE data sets: collection by batched rollouts, NaN rejection, split by scenario, NPZ
round trip and load errors."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.model import datasets
from mjx_musc.model.datasets import Dataset

# Chunks of 3 scenarios × 2 keyframes with 2 pushes: the rollout shapes of
# tests/test_simulate.py's random-push tests, so one compile serves both in a session.
SMALL = dict(n_scenarios=12, n_keyframes=2, batch_size=3, keyframes_per_target=1,
             move_keyframes=1, n_pushes=2, verbose=False)


@pytest.fixture(scope="module")
def small(body, default_params) -> Dataset:
  return datasets.collect(body, default_params, seed=3, **SMALL)


def test_collect_shapes_and_metadata(small, body):
  n, nj = body.n_muscles, len(body.spec.joint_names)
  N = 12 * 2
  assert len(small) == N
  assert small.theta.shape == (N, nj) and small.f.shape == (N, n) and small.l.shape == (N, n)
  assert small.external_force.shape == (N, 3)
  assert small.theta.dtype == np.float32 and small.scenario.dtype == np.int32
  for a in (small.theta, small.f, small.l, small.external_force):
    assert np.isfinite(a).all()
  assert sorted(set(small.scenario.tolist())) == list(range(12))
  assert (np.bincount(small.scenario) == 2).all()
  assert small.keyframe.tolist() == [0, 1] * 12
  meta = small.metadata
  assert meta["muscle_names"] == list(body.spec.muscle_names)
  assert meta["joint_names"] == list(body.spec.joint_names)
  assert meta["realism"]["sensor_noise_std"] == pytest.approx(1.0)
  assert meta["realism"]["elastic_degradation"] == pytest.approx(0.0)
  assert meta["counts"]["n_samples"] == N and meta["counts"]["n_kept"] == 12
  assert meta["seed"] == 3 and meta["rejected_scenarios"] == []
  json.dumps(meta)  # JSON-able
  # Muscles are taut and in the load-cell range; lengths are plausible path lengths.
  assert np.median(small.f) > 10.0 and small.f.max() < 700.0
  assert (small.l > 0.0).all() and (small.l < 0.5).all()



def test_collect_runs_one_rollout_program_for_every_chunk(body, default_params, monkeypatch):
  """Every chunk (the padded last one too) hands the rollout its inputs placed alike, so one
  compiled program and one dispatch signature serve them all."""
  from mjx_musc.sim import simulate

  real = datasets.rollouts.batch_rollout_chunks
  placements = []

  def spy(body, params, scen, *args, **kw):
    placements.append({(type(x).__name__, getattr(x, "committed", None))
                       for x in jax.tree.leaves((params, scen))})
    return real(body, params, scen, *args, **kw)

  monkeypatch.setattr(datasets.rollouts, "batch_rollout_chunks", spy)
  n0 = simulate.batch_rollout_jit._cache_size()
  datasets.collect(body, default_params, seed=5, **dict(SMALL, n_scenarios=11))  # 4 chunks
  assert len(placements) == 4 and all(p == {("ndarray", None)} for p in placements)
  assert simulate.batch_rollout_jit._cache_size() <= n0 + 1

def test_collect_rejects_nonfinite_rollouts(body, default_params, monkeypatch):
  real = datasets.rollouts.batch_rollout_chunks
  calls = []

  def poisoned(*args, **kw):
    out = real(*args, **kw)
    calls.append(1)
    if len(calls) == 2:  # chunk 2 = scenarios 3, 4, 5: poison scenario 4
      out["l"] = out["l"].copy()
      out["l"][1, 0, 0] = np.nan
    return out

  monkeypatch.setattr(datasets.rollouts, "batch_rollout_chunks", poisoned)
  ds = datasets.collect(body, default_params, seed=3, max_reject_fraction=0.1, **SMALL)
  assert ds.metadata["rejected_scenarios"] == [4]
  assert 4 not in ds.scenario and len(ds) == 11 * 2
  assert ds.metadata["counts"]["n_rejected"] == 1
  calls.clear()
  with pytest.raises(mm.NonFiniteRolloutError) as e:
    datasets.collect(body, default_params, seed=3, max_reject_fraction=0.0, **SMALL)
  assert e.value.scenarios == [4]


def test_finite_targets_replaces_bad_draws():
  ok = np.array([[True, True, True, True], [False, True, True, True], [True, False, False, True],
                 [False, False, False, True]])
  pick, n = datasets._finite_targets(ok, 2)
  assert pick.tolist() == [[0, 1], [1, 2], [0, 3], [3, 0]]
  assert n.tolist() == [0, 1, 1, 2]


def test_segment_schedule():
  seg, w, off = datasets.segment_schedule(7, 3, 2)
  assert seg.tolist() == [0, 0, 0, 1, 1, 1, 2]
  assert w.tolist() == [1, 1, 1, 0.5, 1, 1, 0.5]
  assert off.tolist() == [0, 1, 2, 0, 1, 2, 0]


@pytest.mark.parametrize("kw, field", [
    (dict(n_scenarios=0), "n_scenarios"), (dict(move_keyframes=3), "move_keyframes"),
    (dict(f_min_range=(30.0, 10.0)), "f_min_range"), (dict(max_force=-1.0), "max_force"),
    (dict(drop_after_change=1), "drop_after_change"), (dict(spare_targets=-1), "spare_targets")])
def test_collect_argument_errors(body, default_params, kw, field):
  args = dict(SMALL, **kw)
  with pytest.raises(mm.ConfigError, match=field):
    datasets.collect(body, default_params, seed=0, **args)


def _synthetic(n_scenarios: int = 20, per: int = 3) -> Dataset:
  rng = np.random.default_rng(0)
  N = n_scenarios * per
  return Dataset(theta=rng.normal(size=(N, 5)).astype(np.float32),
                 f=rng.normal(size=(N, 4)).astype(np.float32),
                 l=rng.normal(size=(N, 4)).astype(np.float32),
                 scenario=np.repeat(np.arange(n_scenarios, dtype=np.int32) * 2, per),
                 keyframe=np.tile(np.arange(per, dtype=np.int32), n_scenarios),
                 external_force=np.zeros((N, 3), np.float32), metadata={"seed": 0})


@pytest.mark.parametrize("fractions", [(0.8, 0.1, 0.1), (0.5, 0.5), (0.34, 0.33, 0.33)])
def test_split_by_scenario(fractions):
  ds = _synthetic()
  parts = datasets.split(ds, fractions, seed=1)
  assert len(parts) == len(fractions)
  sets = [set(p.scenario.tolist()) for p in parts]
  for i in range(len(sets)):
    for j in range(i + 1, len(sets)):
      assert not sets[i] & sets[j]
  assert set().union(*sets) == set(ds.scenario.tolist())
  assert sum(len(p) for p in parts) == len(ds)
  for p, fr in zip(parts, fractions):
    assert abs(len(p.scenarios) - fr * 20) <= 1
    assert p.metadata["split_scenarios"] == sorted(p.scenarios.tolist())
  again = datasets.split(ds, fractions, seed=1)
  assert all((a.scenario == b.scenario).all() for a, b in zip(parts, again))
  other = datasets.split(ds, fractions, seed=2)
  assert any(set(a.scenario) != set(b.scenario) for a, b in zip(parts, other))


def test_split_of_collected_data(small):
  train, val, test = datasets.split(small, seed=0)
  assert [p.metadata["split"] for p in (train, val, test)] == ["train", "val", "test"]
  assert len(train.scenarios) >= 8 and len(val.scenarios) >= 1 and len(test.scenarios) >= 1
  assert not set(train.scenarios) & (set(val.scenarios) | set(test.scenarios))


def test_split_errors():
  with pytest.raises(mm.ConfigError, match="sum to 1"):
    datasets.split(_synthetic(), (0.5, 0.4))
  with pytest.raises(mm.ConfigError, match="cannot fill"):
    datasets.split(_synthetic(2), (0.4, 0.3, 0.3))


def test_save_load_round_trip(small, tmp_path):
  path = datasets.save_dataset(tmp_path / "data.npz", small)
  loaded = datasets.load_dataset(path)
  for name in datasets.ARRAYS:
    a, b = getattr(small, name), getattr(loaded, name)
    assert a.dtype == b.dtype and np.array_equal(a, b), name
  assert loaded.metadata == json.loads(json.dumps(small.metadata))
  with np.load(path, allow_pickle=False) as f:  # plain arrays only
    assert set(f.files) == set(datasets.ARRAYS) | {datasets.METADATA_KEY}
  assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary


def test_load_errors_name_the_file(tmp_path):
  missing = tmp_path / "nope.npz"
  with pytest.raises(mm.ConfigError, match="nope.npz"):
    datasets.load_dataset(missing)
  garbage = tmp_path / "garbage.npz"
  garbage.write_bytes(b"this is not a zip file")
  with pytest.raises(mm.ConfigError, match="garbage.npz"):
    datasets.load_dataset(garbage)
  other = tmp_path / "other.npz"
  np.savez(other, x=np.zeros(3))
  with pytest.raises(mm.ConfigError, match=r"other.npz.*missing"):
    datasets.load_dataset(other)
  ds = _synthetic()
  path = datasets.save_dataset(tmp_path / "bad.npz", ds)
  arrays = dict(np.load(path, allow_pickle=False))
  arrays["l"] = arrays["l"][:5]
  np.savez(path, **arrays)
  with pytest.raises(mm.ConfigError, match="bad.npz"):
    datasets.load_dataset(path)


def test_analytic_samples_follow_the_static_relation(body, exact_params):
  ds = datasets.analytic_samples(body, exact_params, n_samples=16, seed=0)
  assert ds.theta.shape == (16, 5) and ds.l.shape == (16, body.n_muscles)
  from mjx_musc.model import body_model
  h = body_model.analytic_h_l(body, exact_params)
  # jit: one compile of the kinematics instead of op-by-op dispatch (which compiles every
  # primitive of MJX's wrapping at these shapes, ~1 min on a 2-core CI machine).
  l = np.asarray(jax.jit(jax.vmap(h))(ds.theta, ds.f))
  np.testing.assert_allclose(l, ds.l, atol=2e-6)
  degraded = mm.sim_params(body, realism=mm.RealismConfig(enabled=True, sensor_noise_std=0.0,
                                                          elastic_degradation=0.2))
  ds2 = datasets.analytic_samples(body, degraded, n_samples=16, seed=0)
  # A softer element stretches more at the same tension: shorter motor-side lengths.
  assert (ds2.l < ds.l).all()
