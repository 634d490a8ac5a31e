"""Musculoskeletal AutoEncoder: masking, shapes, training, online update, the derived
body-model functions through ``body_model``, metrics and orbax checkpoints."""

from __future__ import annotations

import dataclasses
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.model import body_model, datasets, elastic, mae, mae_training

# As tests/test_datasets.py's SMALL: the same compiled rollout serves both.
ROLLOUTS = dict(n_scenarios=12, n_keyframes=2, batch_size=3, keyframes_per_target=1,
                move_keyframes=1, n_pushes=2, verbose=False)
SMALL_NET = mae.MAEConfig(hidden_sizes=(64, 64), epochs=40, batch_size=128, warmup_steps=20,
                          learning_rate=3e-3, seed=0)


@pytest.fixture(scope="module")
def static_data(body, default_params):
  """Exact static relation (no simulation): nominal train/test and a degraded element."""
  nominal = datasets.analytic_samples(body, default_params, n_samples=2048, seed=0)
  degraded = datasets.analytic_samples(
      body, mm.sim_params(body, realism=mm.RealismConfig(elastic_degradation=0.2)),
      n_samples=1024, seed=1)
  train, test = datasets.split(nominal, (0.75, 0.25), seed=0)
  d_train, d_test = datasets.split(degraded, (0.5, 0.5), seed=0)
  return dict(train=train, test=test, d_train=d_train, d_test=d_test)


@pytest.fixture(scope="module")
def trained(static_data):
  return mae_training.train(static_data["train"], static_data["test"], SMALL_NET)


def test_training_lowers_the_loss(trained):
  model, history = trained
  assert len(history) == SMALL_NET.epochs
  first, last = history[0], history[-1]
  # 480 steps of a small net: the losses fall well below the first epoch's.
  assert last["train_loss"] < 0.4 * first["train_loss"]
  assert last["val_loss"] < 0.4 * first["val_loss"]
  assert last["val_est_deg"] < first["val_est_deg"]
  for key in ("epoch", "step", "lr", "time_s", "val_loss_theta_from_f_l", "val_loss_l_from_theta_f",
              "val_loss_f_from_theta_l", "val_loss_autoencode", "val_h_l_mm", "val_h_f_N"):
    assert key in last
  assert [r["epoch"] for r in history] == list(range(1, SMALL_NET.epochs + 1))


def test_normalizer_fits_training_data(trained, static_data):
  model, _ = trained
  nz = model.normalizer
  tr = static_data["train"]
  np.testing.assert_allclose(nz.l_mean, tr.l.mean(0), rtol=1e-5)
  np.testing.assert_allclose(nz.f_std, tr.f.std(0), rtol=1e-4)
  zt, zf, zl = nz.normalize(tr.theta, tr.f, tr.l)
  np.testing.assert_allclose(np.asarray(nz.denormalize(zt, zf, zl)[2]), tr.l, atol=1e-6)


@pytest.mark.parametrize("mask", [(1, 1, 0), (0, 1, 1), (1, 0, 1), (0, 0, 1), (1, 0, 0)])
def test_masked_input_is_not_read(trained, static_data, mask):
  model, _ = trained
  te = static_data["test"]
  x = [jnp.asarray(te.theta[:32]), jnp.asarray(te.f[:32]), jnp.asarray(te.l[:32])]
  ref = jax.jit(mae.predict)(model, *x, jnp.asarray(mask))
  rng = np.random.default_rng(0)
  for k in range(3):
    if mask[k]:
      continue
    for junk in (rng.normal(size=x[k].shape) * 1e3, np.full(x[k].shape, np.nan)):
      y = list(x)
      y[k] = jnp.asarray(junk, jnp.float32)
      out = jax.jit(mae.predict)(model, *y, jnp.asarray(mask))
      for a, b in zip(ref, out):
        assert np.array_equal(np.asarray(a), np.asarray(b))  # bitwise
  # And the given inputs do matter.
  k = mask.index(1)
  y = list(x)
  y[k] = y[k] + 0.1
  assert not np.array_equal(np.asarray(mae.predict(model, *y, jnp.asarray(mask))[0]),
                            np.asarray(ref[0]))


def test_derived_function_shapes(trained, body):
  model, _ = trained
  n, nj = body.n_muscles, len(body.spec.joint_names)
  th, f, l = jnp.zeros(nj), jnp.full((n,), 50.0), jnp.full((n,), 0.15)
  assert mae.h_l(model)(th, f).shape == (n,)
  assert mae.h_theta(model)(f, l).shape == (nj,)
  assert mae.h_f(model)(th, l).shape == (n,)
  assert mae.est(model, f, l).shape == (nj,)
  B = 7
  thb, fb, lb = jnp.zeros((B, nj)), jnp.full((B, n), 50.0), jnp.full((B, n), 0.15)
  assert jax.jit(mae.h_l(model))(thb, fb).shape == (B, n)
  assert jax.vmap(mae.h_theta(model))(fb, lb).shape == (B, nj)
  np.testing.assert_allclose(jax.vmap(mae.h_theta(model))(fb, lb), mae.h_theta(model)(fb, lb),
                             rtol=1e-5, atol=1e-6)
  out = mae.predict(model, thb, fb, lb, jnp.ones((B, 3)))
  assert [o.shape for o in out] == [(B, nj), (B, n), (B, n)]
  assert model.muscle_names == body.spec.muscle_names


def test_mae_plugs_into_the_body_model(trained, body, default_params):
  model, _ = trained
  h = mae.h_l(model)
  theta = jnp.deg2rad(jnp.array([30.0, 15.0, 0.0, 60.0, 0.0]))
  f = jnp.full((body.n_muscles,), 30.0)
  # Jitted: eagerly, the Jacobians through the network and MJX's tendons were ~850 small
  # programs compiled one by one (25 s on 2 cores).
  G = jax.jit(lambda th: body_model.muscle_jacobian(h, th, f))(theta)
  assert G.shape == (body.n_muscles, len(body.spec.joint_names))
  assert np.isfinite(np.asarray(G)).all()
  # Reverse mode agrees with forward mode.
  G_rev = jax.jit(lambda th: jax.jacrev(h, argnums=0)(th, f))(theta)
  np.testing.assert_allclose(G, G_rev, rtol=1e-4, atol=1e-6)
  # The learned Jacobian resembles the exact one (moment arms, m/rad).
  G_exact = jax.jit(lambda th: body_model.muscle_jacobian(
      body_model.analytic_h_l(body, default_params), th, f))(theta)
  assert np.abs(np.asarray(G - G_exact)).mean() < 0.5 * np.abs(np.asarray(G_exact)).mean()
  l_ref, f_ref = jax.jit(lambda th: body_model.ctrl(body, default_params, h, th))(theta)
  assert l_ref.shape == f_ref.shape == (body.n_muscles,)
  assert np.isfinite(np.asarray(l_ref)).all() and (np.asarray(f_ref) >= 20.0 - 1e-3).all()


def test_evaluate_metrics(trained, static_data, body):
  model, _ = trained
  ev = mae.evaluate(model, static_data["test"])
  json.dumps(ev)
  assert ev["n_samples"] == len(static_data["test"])
  assert 0 < ev["est_median_deg"] <= ev["est_p95_deg"] <= ev["est_max_deg"]
  assert ev["est_mean_deg"] < 5.0  # a small net after a few seconds of training
  assert set(ev["est_per_joint"]) == set(body.spec.joint_names)
  assert np.mean([v["mean_deg"] for v in ev["est_per_joint"].values()]) == pytest.approx(
      ev["est_mean_deg"], rel=1e-5)
  assert ev["h_l_mean_mm"] > 0 and ev["h_f_mean_N"] > 0
  assert set(ev["h_l_per_muscle_mm"]) == set(body.spec.muscle_names)


def test_online_update_adapts_to_a_degraded_element(trained, static_data):
  model, _ = trained
  before = mae.evaluate(model, static_data["d_test"])
  nominal_before = mae.evaluate(model, static_data["test"])
  updated, hist = mae_training.online_update(model, static_data["d_train"],
                                             static_data["train"], steps=300,
                                             replay_fraction=0.3, log_every=100,
                                             learning_rate=1e-3)
  after = mae.evaluate(updated, static_data["d_test"])
  assert [r["step"] for r in hist] == [100, 200, 300]
  assert after["h_l_mean_mm"] < 0.8 * before["h_l_mean_mm"], (before["h_l_mean_mm"],
                                                              after["h_l_mean_mm"])
  assert after["est_mean_deg"] < before["est_mean_deg"]
  # The replayed nominal data keep the model from forgetting the normaliser's world.
  assert mae.evaluate(updated, static_data["test"])["est_mean_deg"] < 3 * nominal_before[
      "est_mean_deg"]
  # The input model is unchanged (pure function).
  assert mae.evaluate(model, static_data["d_test"])["h_l_mean_mm"] == before["h_l_mean_mm"]


def test_training_on_collected_rollouts(body, default_params):
  ds = datasets.collect(body, default_params, seed=5, **ROLLOUTS)
  train, val, _ = datasets.split(ds, seed=0)
  cfg = dataclasses.replace(SMALL_NET, epochs=20, batch_size=8)
  model, history = mae_training.train(train, val, cfg)
  assert history[-1]["train_loss"] < 0.7 * history[0]["train_loss"]


def test_checkpoint_round_trip(trained, static_data, tmp_path, body):
  model, _ = trained
  path = mae.save_mae(tmp_path / "mae", model)
  assert (path / mae.CONFIG_FILE).is_file() and (path / mae.STATE_DIR).is_dir()
  loaded = mae.load_mae(path, body=body, config=SMALL_NET)
  assert loaded.config == model.config and loaded.muscle_names == model.muscle_names
  te = static_data["test"]
  for fn in (mae.h_theta, mae.h_l, mae.h_f):
    a = fn(model)(jnp.asarray(te.f if fn is mae.h_theta else te.theta),
                  jnp.asarray(te.l if fn is not mae.h_l else te.f))
    b = fn(loaded)(jnp.asarray(te.f if fn is mae.h_theta else te.theta),
                   jnp.asarray(te.l if fn is not mae.h_l else te.f))
    assert np.array_equal(np.asarray(a), np.asarray(b))
  for x, y in zip(jax.tree.leaves(model), jax.tree.leaves(loaded)):
    assert np.array_equal(np.asarray(x), np.asarray(y))
  with pytest.raises(mm.ConfigError, match="exists"):
    mae.save_mae(path, model)
  mae.save_mae(path, model, overwrite=True)
  assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers


def test_checkpoint_errors(trained, tmp_path):
  model, _ = trained
  with pytest.raises(mm.ConfigError, match=r"nothing_here.*does not exist"):
    mae.load_mae(tmp_path / "nothing_here")
  (tmp_path / "empty").mkdir()
  with pytest.raises(mm.ConfigError, match=r"empty is not an MAE checkpoint"):
    mae.load_mae(tmp_path / "empty")
  path = mae.save_mae(tmp_path / "ck", model)
  with pytest.raises(mm.ConfigError, match=r"ck is incompatible: 15 muscles, expected 12"):
    mae.load_mae(path, n_muscles=12)
  with pytest.raises(mm.ConfigError, match=r"hidden_sizes \(64, 64\), expected \(32, 32\)"):
    mae.load_mae(path, config=dataclasses.replace(SMALL_NET, hidden_sizes=(32, 32)))
  with pytest.raises(mm.ConfigError, match="joints"):
    mae.load_mae(path, joint_names=["a", "b", "c", "d", "e"])
  # A header that does not match the stored arrays (e.g. edited by hand).
  header = json.loads((path / mae.CONFIG_FILE).read_text())
  header["config"]["hidden_sizes"] = [64, 32]
  (path / mae.CONFIG_FILE).write_text(json.dumps(header))
  with pytest.raises(mm.ConfigError, match=r"ck is incompatible: .*shape"):
    mae.load_mae(path)
  header["format"] = "something else"
  (path / mae.CONFIG_FILE).write_text(json.dumps(header))
  with pytest.raises(mm.ConfigError, match="format"):
    mae.load_mae(path)
  (path / mae.CONFIG_FILE).write_text("{not json")
  with pytest.raises(mm.ConfigError, match="unreadable"):
    mae.load_mae(path)


def test_config_validation():
  # One style: the dataclass only normalises types; check_mae_config names the key.
  with pytest.raises(mm.ConfigError, match=r"experiment\.network\.activation"):
    mae.check_mae_config(mae.MAEConfig(activation="sigmoidish"), "experiment.network")
  with pytest.raises(mm.ConfigError, match=r"mae\.mask_probs"):
    mae.check_mae_config(mae.MAEConfig(mask_probs=(1.0,)))
  with pytest.raises(mm.ConfigError, match="masks"):
    mae.check_mae_config(mae.MAEConfig(masks=((1, 2, 0),), mask_probs=(1.0,)))
  with pytest.raises(mm.ConfigError, match=r"mae\.epochs"):  # init_model checks its config
    mae.init_model(mae.MAEConfig(epochs=0), None, n_joints=1, n_muscles=1)
  with pytest.raises(mm.ConfigError, match=r"^checkpoint x: mae\.hidden_sizes"):
    mae.MAEConfig.from_dict({"hidden_sizes": [0]}, where="checkpoint x")
  with pytest.raises(mm.ConfigError, match="unknown"):
    mae.MAEConfig.from_dict({"hidden": [3]})
  cfg = mae.MAEConfig.from_dict(json.loads(json.dumps(SMALL_NET.to_dict())))
  assert cfg == SMALL_NET and hash(cfg) == hash(SMALL_NET)
  assert mae.mask_name((0, 1, 1)) == "theta_from_f_l" and mae.mask_name((0, 0, 1)) == "mask_001"


# --------------------------------------------------------------- elastic correction


def test_elastic_correction_is_piecewise_linear_with_linear_ends():
  knots = jnp.array([0.0, 10.0, 30.0])
  corr = elastic.ElasticCorrection(knots=knots, offsets=jnp.array([[0.0, 1.0, 3.0],
                                                                   [2.0, 2.0, 0.0]]))
  f = jnp.array([[5.0, 20.0], [-10.0, 40.0], [30.0, 0.0]])
  np.testing.assert_allclose(np.asarray(corr(f)), [[0.5, 1.0], [-1.0, -1.0], [3.0, 2.0]],
                             rtol=1e-6, atol=1e-6)
  basis = elastic.hat_basis(np.asarray(f)[:, 0], np.asarray(knots))
  np.testing.assert_allclose(basis @ np.array([0.0, 1.0, 3.0]), np.asarray(corr(f))[:, 0],
                             rtol=1e-6, atol=1e-6)


def _linear_body(n_joints: int = 3, n: int = 6, seed: int = 0):
  """A hand-built linear body: ``l = b + A θ − f / k`` (moment arms ``A``, springs ``k``)."""
  rng = np.random.default_rng(seed)
  a = rng.uniform(-0.03, 0.03, (n, n_joints)).astype(np.float32)
  b = rng.uniform(0.2, 0.3, n).astype(np.float32)
  k = rng.uniform(1e4, 3e4, n).astype(np.float32)
  return lambda k_: (lambda theta, f: b + theta @ a.T - f / k_), a, k


def test_elastic_update_on_a_linear_body_lowers_ctrl_error_on_the_degraded_element_only():
  """One element of a linear body 40 % softer: a(f) fitted to its samples removes CTRL's
  length error at CTRL's own (θ_ref, f_ref) on that muscle and changes no other muscle,
  nor the moment arms G."""
  h, a_true, k = _linear_body()
  soft = k.copy()
  soft[2] *= 0.6
  model_hl, body_hl = h(jnp.asarray(k)), h(jnp.asarray(soft))
  rng = np.random.default_rng(1)
  theta = rng.uniform(-1.0, 1.0, (400, 3)).astype(np.float32)
  f = rng.uniform(10.0, 200.0, (400, 6)).astype(np.float32)
  corr, info = elastic.fit_elastic_correction(f, body_hl(theta, f) - model_hl(theta, f))
  assert info["residual_rms_after_mm"][2] < 0.02 * info["residual_rms_before_mm"][2]
  # CTRL on the linear body: f_ref balancing a torque at each target (G = A), l_ref = h_l.
  targets = rng.uniform(-1.0, 1.0, (32, 3)).astype(np.float32)
  tau = jnp.asarray(rng.uniform(-2.0, 2.0, (32, 3)), jnp.float32)
  f_ref = jax.vmap(lambda t: body_model.tension_solve(jnp.asarray(a_true), t, f_min=20.0))(tau)
  truth = body_hl(targets, f_ref)
  before = np.abs(np.asarray(model_hl(targets, f_ref) - truth)).mean(0)
  after = np.abs(np.asarray(model_hl(targets, f_ref) + corr(f_ref) - truth)).mean(0)
  assert before[2] > 5e-4 and after[2] < 0.02 * before[2], (before, after)
  others = np.arange(6) != 2
  np.testing.assert_allclose(after[others], before[others], atol=2e-6)  # ≤ 2 µm: unchanged
  g = lambda fn: np.asarray(body_model.muscle_jacobian(fn, jnp.asarray(targets[0]), f_ref[0]))
  np.testing.assert_allclose(g(lambda th, ff: model_hl(th, ff) + corr(ff)), g(model_hl),
                             atol=1e-6)


def test_mae_with_an_elastic_correction_applies_it_to_every_relation(trained, static_data):
  """h_l + a(f); EST of l − a(f); h_f by the fixed point; the correction fitted on top of the
  MAE lowers its h_l error on the degraded arm's samples."""
  model, _ = trained
  updated, info = mae_training.fit_elastic_correction(model, static_data["d_train"])
  assert np.mean(info["residual_rms_after_mm"]) < np.mean(info["residual_rms_before_mm"])
  te = static_data["d_test"]
  th, f, l = (jnp.asarray(x) for x in (te.theta, te.f, te.l))
  a = updated.elastic
  np.testing.assert_allclose(np.asarray(mae.h_l(updated)(th, f)),
                             np.asarray(mae.h_l(model)(th, f) + a(f)), atol=1e-6)
  np.testing.assert_allclose(np.asarray(mae.est(updated, f, l)),
                             np.asarray(mae.est(model, f, l - a(f))), atol=1e-6)
  f0 = mae.h_f(model)(th, l)  # h_f: the network's f̂₀ of l stands in for f inside a
  np.testing.assert_allclose(np.asarray(mae.h_f(updated)(th, l)),
                             np.asarray(mae.h_f(model)(th, l - a(f0))), rtol=1e-5, atol=1e-3)
  assert mae.evaluate(updated, te)["h_l_mean_mm"] < mae.evaluate(model, te)["h_l_mean_mm"]


def test_elastic_model_round_trips_and_refuses_a_network_update(trained, static_data,
                                                                tmp_path, body):
  model, _ = trained
  updated, _ = mae_training.fit_elastic_correction(model, static_data["d_train"])
  loaded = mae.load_mae(mae.save_mae(tmp_path / "mae", updated), body=body)
  te = static_data["d_test"]
  np.testing.assert_array_equal(np.asarray(mae.est(loaded, te.f, te.l)),
                                np.asarray(mae.est(updated, te.f, te.l)))
  with pytest.raises(mm.ConfigError, match="elastic correction"):
    mae_training.online_update(updated, static_data["d_train"], steps=1)
  with pytest.raises(mm.ConfigError, match="knot_spacing"):
    mae_training.fit_elastic_correction(model, static_data["d_train"], knot_spacing=0.0)


# ------------------------------------------------- the history MAE (issue 34 item 4)


def _sequences(n_scen: int = 6, T: int = 5, n: int = 3, seed: int = 0) -> datasets.Dataset:
  """Rows ordered as datasets.collect writes them (scenario, then keyframe), with one
  analytic-like row (keyframe 0, a scenario number that collides) at the end."""
  rng = np.random.default_rng(seed)
  f = rng.normal(size=(n_scen * T + 1, n)).astype(np.float32)
  l = rng.normal(size=(n_scen * T + 1, n)).astype(np.float32)
  scen = np.r_[np.repeat(np.arange(n_scen), T), 0].astype(np.int32)
  key = np.r_[np.tile(np.arange(T), n_scen), 0].astype(np.int32)
  return datasets.Dataset(theta=np.zeros((len(f), 2), np.float32), f=f, l=l, scenario=scen,
                          keyframe=key, external_force=np.zeros((len(f), 3), np.float32))


def _body_sequences(body) -> datasets.Dataset:
  """:func:`_sequences` in the body's sizes (16 scenarios of 6 keyframes), random θ."""
  ds = _sequences(n_scen=16, T=6, n=body.n_muscles, seed=1)
  return dataclasses.replace(ds, theta=np.random.default_rng(2).normal(
      size=(len(ds), len(body.spec.joint_names))).astype(np.float32),
      metadata={"muscle_names": list(body.spec.muscle_names),
                "joint_names": list(body.spec.joint_names)})


def test_history_rates_of_a_data_set_are_those_of_its_sequences():
  """The rates a history MAE trains on (per sample, from the data set's order) are the
  rates it reads at use (along a recorded sequence): c_t = [Δf_t, Δl_t, Δf_{t−1}, …]."""
  ds, T, n, k = _sequences(), 5, 3, 2
  c = mae.dataset_context(ds, k)
  assert c.shape == (len(ds), 2 * n * k)
  seq = mae.sequence_context(ds.f[:-1].reshape(6, T, n), ds.l[:-1].reshape(6, T, n), k)
  np.testing.assert_allclose(np.asarray(seq).reshape(-1, 2 * n * k), c[:-1], rtol=0, atol=1e-6)
  # Scenario 0, keyframe 3: lag 0 is x_3 − x_2, lag 1 is x_2 − x_1.
  np.testing.assert_allclose(c[3, :n], ds.f[3] - ds.f[2], atol=1e-6)
  np.testing.assert_allclose(c[3, 2 * n:3 * n], ds.f[2] - ds.f[1], atol=1e-6)
  assert not c[0].any() and not c[T].any()  # a scenario's first keyframe: at rest
  assert not c[T + 1, 2 * n:].any()  # keyframe 1 has no rate one keyframe back
  assert not c[-1].any()  # the last row's predecessor is another scenario's keyframe 4


def test_a_history_mae_reads_the_rates_and_round_trips(tmp_path, body):
  ds = _body_sequences(body)
  cfg = dataclasses.replace(SMALL_NET, hidden_sizes=(16,), epochs=2, batch_size=32, history=2)
  model, hist = mae_training.train(ds, ds, cfg)
  assert np.isfinite(hist[-1]["val_est_deg"])
  assert model.normalizer.context_scale.shape == (2 * body.n_muscles * 2,)
  f, l = ds.f[:-1].reshape(16, 6, -1), ds.l[:-1].reshape(16, 6, -1)
  bm = mae.mae_body_model(model, body, mm.sim_params(body))
  seq = np.asarray(bm.est_sequence(jnp.asarray(f), jnp.asarray(l)))
  # The sequence's EST is the network with each keyframe's rates; without them (at rest,
  # h_θ) it differs wherever the muscles moved.
  ctx = mae.sequence_context(f, l, 2)
  z = jnp.zeros(f.shape[:-1] + (model.n_joints,))
  np.testing.assert_allclose(
      seq, mae.predict(model, z, f, l, mae.MASK_THETA_FROM_F_L, ctx)[0], atol=1e-6)
  assert not np.allclose(seq[:, 1:], np.asarray(bm.h_theta(jnp.asarray(f), jnp.asarray(l)))[:, 1:])
  np.testing.assert_allclose(seq[:, 0], np.asarray(bm.h_theta(jnp.asarray(f[:, 0]),
                                                              jnp.asarray(l[:, 0]))), atol=1e-6)
  loaded = mae.load_mae(mae.save_mae(tmp_path / "h", model), body=body)
  assert loaded.config.history == 2
  np.testing.assert_array_equal(np.asarray(loaded.normalizer.context_scale),
                                np.asarray(model.normalizer.context_scale))
  np.testing.assert_array_equal(
      np.asarray(mae.mae_body_model(loaded, body, mm.sim_params(body)).est_sequence(
          jnp.asarray(f), jnp.asarray(l))), seq)


def _drop_key(d, key):
  """Remove ``key`` wherever it is in nested dicts; whether it was there."""
  found = d.pop(key, None) is not None
  for v in d.values():
    if isinstance(v, dict):
      found = _drop_key(v, key) or found
  return found


def test_direction_memory_keeps_the_sign_of_the_last_move():
  """A direction memory (mae.direction_memory = ε) reads per muscle the sign of its last
  keyframe length change larger than ε, kept while the muscle holds still, 0 before any
  move; the data set's chains give the same as the recorded sequences."""
  ds, T, n = _sequences(), 5, 3
  eps = 0.5
  l = np.zeros((6, T, n), np.float32)
  l[0, :, 0] = [0.0, 1.0, 1.2, 1.2, 0.1]  # up (+1), small (kept), still (kept), down (−1)
  l[1, :, 1] = [0.0, 0.0, -2.0, -2.3, -2.3]
  ds = dataclasses.replace(ds, l=np.r_[l.reshape(-1, n), np.full((1, n), 9.0, np.float32)])
  c = mae.dataset_context(ds, 0, eps)
  assert c.shape == (len(ds), n)
  np.testing.assert_array_equal(c[:T, 0], [0, 1, 1, 1, -1])
  np.testing.assert_array_equal(c[T:2 * T, 1], [0, 0, -1, -1, -1])
  assert not c[:T, 1:].any() and not c[-1].any()  # never moved; a chain's own first row
  seq = mae.sequence_context(ds.f[:-1].reshape(6, T, n), l, 0, eps)
  np.testing.assert_array_equal(np.asarray(seq).reshape(-1, n), c[:-1])
  # With rates too: the directions come last, the rates as without them.
  both = mae.dataset_context(ds, 2, eps)
  np.testing.assert_array_equal(both[:, :4 * n], mae.dataset_context(ds, 2))
  np.testing.assert_array_equal(both[:, 4 * n:], c)
  cfg = dataclasses.replace(SMALL_NET, direction_memory=eps)
  assert mae.context_size(cfg, n) == n and mae.reads_context(cfg)
  nz = mae.fit_normalizer(ds, 0, eps)
  np.testing.assert_array_equal(np.asarray(mae.context_z(c, nz.context_scale)), c)  # z_d = d
  for bad in (-1.0, float("inf"), True):
    with pytest.raises(mm.ConfigError, match=r"mae\.direction_memory must be a finite length"):
      mae.check_mae_config(dataclasses.replace(SMALL_NET, direction_memory=bad))


def test_a_direction_memory_mae_trains_and_round_trips(tmp_path, body):
  ds = _body_sequences(body)
  cfg = dataclasses.replace(SMALL_NET, hidden_sizes=(16,), epochs=2, batch_size=32,
                            direction_memory=0.5)
  model, hist = mae_training.train(ds, ds, cfg)
  assert np.isfinite(hist[-1]["val_est_deg"])
  f, l = ds.f[:-1].reshape(16, 6, -1), ds.l[:-1].reshape(16, 6, -1)
  seq = np.asarray(mae.mae_body_model(model, body, mm.sim_params(body)).est_sequence(
      jnp.asarray(f), jnp.asarray(l)))
  loaded = mae.load_mae(mae.save_mae(tmp_path / "d", model), body=body)
  assert loaded.config.direction_memory == 0.5
  # A checkpoint from before the field (its mae.json without it) loads as the static MAE's.
  static, _ = mae_training.train(ds, ds, dataclasses.replace(cfg, direction_memory=0.0))
  path = mae.save_mae(tmp_path / "old", static)
  meta_path = next(pathlib.Path(path).rglob("mae.json"))
  meta = json.loads(meta_path.read_text())
  assert _drop_key(meta, "direction_memory")
  meta_path.write_text(json.dumps(meta))
  old = mae.load_mae(path, body=body)
  assert old.config.direction_memory == 0.0 and old.normalizer.context_scale is None
  np.testing.assert_array_equal(
      np.asarray(mae.mae_body_model(loaded, body, mm.sim_params(body)).est_sequence(
          jnp.asarray(f), jnp.asarray(l))), seq)


def test_the_static_mae_ignores_est_sequences_time_axis(trained, body, default_params,
                                                        static_data):
  """history 0 (the default, the paper's MAE): EST of a sequence is h_θ of each keyframe,
  and its checkpoint has no context_scale (older checkpoints load as before)."""
  model, _ = trained
  assert model.config.history == 0 and model.normalizer.context_scale is None
  te = static_data["test"]
  f, l = jnp.asarray(te.f[:12]).reshape(3, 4, -1), jnp.asarray(te.l[:12]).reshape(3, 4, -1)
  bm = mae.mae_body_model(model, body, default_params)
  np.testing.assert_array_equal(np.asarray(bm.est_sequence(f, l)), np.asarray(bm.h_theta(f, l)))
  with pytest.raises(mm.ConfigError, match=r"mae\.history must be an integer >= 0"):
    mae.check_mae_config(dataclasses.replace(SMALL_NET, history=-1))
