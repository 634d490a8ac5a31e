"""LEARNED, the compensation network (mjx_musc.protocol.learned, learned_training, the
learn_compensation runner): its Δl, its checkpoint, its config checks; and (slow, nightly)
the real training run on a shrunken config and a comparison with its checkpoint.

The training run differentiates the MJX reproduction: its reverse-mode program compiles
for about 2 minutes on 2 cores, which is why that part runs in the nightly ``slow`` set
(as the ORACLE's run does); everything else here is cheap.
"""

from __future__ import annotations

import csv
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.errors import ConfigError
from mjx_musc.protocol import compensation, learned, learned_training
from mjx_musc.report.figures import learning_curve_figure
from mjx_musc.runners import comparison, learn_compensation
from mjx_musc.runners.mae import TRAIN_STAGES
from mjx_musc.runners.registry import load_config
import small_configs  # tests/ is on sys.path
from small_configs import SMALL

N, NJ, B, T = 15, 5, 3, 7
MUSCLES = tuple(f"m{i}" for i in range(N))
JOINTS = tuple(f"j{i}" for i in range(NJ))


def _terms(rng: np.random.Generator) -> compensation.CompensationTerms:
  mm = lambda: jnp.asarray(rng.normal(0.0, 1e-3, (B, T, N)), jnp.float32)
  return compensation.CompensationTerms(delta_l_e=mm(), delta_l_h=mm(), delta_l_s=mm(),
                                        theta_est=jnp.asarray(rng.uniform(0, 1, (B, T, NJ)),
                                                              jnp.float32))


def _perturbed(lc: learned.LearnedCompensation, seed: int) -> learned.LearnedCompensation:
  """``lc`` with every weight moved (the last layer no longer zero)."""
  leaves, tree = jax.tree.flatten(lc.params)
  keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
  moved = [x + 0.1 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)]
  return lc.replace(params=jax.tree.unflatten(tree, moved))


def _net(base: str = "ALL-O", window: int = 1) -> learned.LearnedCompensation:
  cfg = learned.LearnedNetworkConfig(hidden_sizes=[16, 8], window=window, base=base)
  return learned.init_learned(cfg, muscle_names=MUSCLES, joint_names=JOINTS)


def test_an_untrained_network_sends_its_base_methods_delta_l():
  rng = np.random.default_rng(0)
  terms, terms_orig = _terms(rng), _terms(rng)
  theta_ref = jnp.asarray(rng.uniform(0, 1, (T, NJ)), jnp.float32)
  total = lambda t: np.asarray(t.delta_l_e + t.delta_l_h + t.delta_l_s)
  for base, want in (("ALL-O", total(terms_orig)), ("ALL", total(terms)),
                     ("NONE", np.zeros((B, T, N)))):
    got = np.asarray(learned.delta_l(_net(base), terms, terms_orig, theta_ref))
    np.testing.assert_array_equal(got, want.astype(np.float32))
  x = learned.features(terms, terms_orig, theta_ref)
  assert x.shape == (B, T, 6 * N + NJ) == (B, T, _net().spec.n_features)
  np.testing.assert_allclose(np.asarray(x[..., :N]), 1e3 * np.asarray(terms.delta_l_e),
                             rtol=1e-6)
  np.testing.assert_allclose(np.asarray(x[..., -NJ:]), np.rad2deg(
      np.asarray(terms.theta_est) - np.asarray(theta_ref)), rtol=1e-5, atol=1e-5)


def test_the_network_reads_its_window_of_keyframes_only():
  """Δl at keyframe t depends on keyframes t−w … t+w (w = 1) and on no other."""
  rng = np.random.default_rng(1)
  terms, terms_orig = _terms(rng), _terms(rng)
  theta_ref = jnp.zeros((T, NJ), jnp.float32)
  lc = _perturbed(_net(window=1), 0)
  base = np.asarray(learned.delta_l(lc, terms, terms_orig, theta_ref))
  assert np.abs(base - np.asarray(learned.delta_l(_net(window=1), terms, terms_orig,
                                                  theta_ref))).max() > 1e-5  # it moved
  t = 3
  poke = terms.replace(delta_l_s=terms.delta_l_s.at[:, t].add(2e-3))
  moved = np.abs(np.asarray(learned.delta_l(lc, poke, terms_orig, theta_ref)) - base).max(
      axis=(0, 2))  # (T,)
  assert (moved[[t - 1, t, t + 1]] > 1e-6).all(), moved
  np.testing.assert_array_equal(moved[[0, 1, 5, 6]], 0.0)
  # The spread of the features (feature_scale) is floored: a constant feature stays finite.
  scale = learned.feature_spread(np.zeros((4, T, 3)))
  np.testing.assert_array_equal(scale, np.full(3, 1e-3, np.float32))


def test_checkpoint_round_trip_is_bit_identical(tmp_path):
  rng = np.random.default_rng(2)
  lc = _perturbed(_net(), 3).replace(
      feature_scale=jnp.asarray(rng.uniform(0.5, 2, _net().spec.n_features), jnp.float32))
  path = learned.save_learned(tmp_path / "compensation", lc, trained_on={"seed": 7})
  back = learned.load_learned(path, muscle_names=MUSCLES, joint_names=JOINTS)
  assert back.spec == lc.spec
  for a, b in zip(jax.tree.leaves(lc), jax.tree.leaves(back), strict=True):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.asarray(b).dtype == np.float32
  terms, terms_orig = _terms(rng), _terms(rng)
  theta_ref = jnp.zeros((T, NJ), jnp.float32)
  np.testing.assert_array_equal(np.asarray(learned.delta_l(lc, terms, terms_orig, theta_ref)),
                                np.asarray(learned.delta_l(back, terms, terms_orig, theta_ref)))
  assert learned.read_header(path)["trained_on"] == {"seed": 7}
  # Never overwritten by accident; a checkpoint of another body, a missing or foreign
  # directory: one line naming the path.
  with pytest.raises(ConfigError, match="exists"):
    learned.save_learned(path, lc)
  learned.save_learned(path, back, overwrite=True)
  with pytest.raises(ConfigError, match=r"is for muscles \['m0'"):
    learned.load_learned(path, muscle_names=MUSCLES[::-1])
  with pytest.raises(ConfigError, match="does not exist"):
    learned.load_learned(tmp_path / "nowhere")
  (tmp_path / "other").mkdir()
  with pytest.raises(ConfigError, match="is not a compensation checkpoint"):
    learned.load_learned(tmp_path / "other")
  header = json.loads((path / learned.CONFIG_FILE).read_text())
  header["spec"]["hidden_sizes"] = [16, 9]
  runs.write_json(path / learned.CONFIG_FILE, header)
  with pytest.raises(ConfigError, match="missing or of another shape"):
    learned.load_learned(path)


def test_the_correction_is_bounded_for_any_input():
  """Property: for random features of any magnitude (µm to 10 m terms) and a network with
  large weights, |Δl − Δl_base| < β·|Δl_base| + c_min at every muscle and keyframe; with
  β = null the same network's correction is not bounded."""
  big = lambda lc, seed: _perturbed(lc, seed).replace(params=jax.tree.map(
      lambda x: 30.0 * x, _perturbed(lc, seed).params))
  for seed in range(12):
    rng = np.random.default_rng(100 + seed)
    scale = 10.0 ** rng.uniform(-3, 4)  # mm: 1 µm .. 10 m
    terms = jax.tree.map(lambda x: x * scale, _terms(rng))
    terms_orig = jax.tree.map(lambda x: x * scale, _terms(rng))
    theta_ref = jnp.asarray(rng.uniform(-3, 3, (T, NJ)), jnp.float32)
    for base in ("ALL-O", "ALL", "NONE"):
      cfg = learned.LearnedNetworkConfig(hidden_sizes=[16, 8], window=1, base=base,
                                         bound_fraction=0.5, bound_floor_mm=2.0)
      lc = big(learned.init_learned(cfg, muscle_names=MUSCLES, joint_names=JOINTS), seed)
      b0 = np.asarray(learned.base_delta_l(base, terms, terms_orig))
      c = np.asarray(learned.delta_l(lc, terms, terms_orig, theta_ref)) - b0
      bound = 0.5 * np.abs(b0) + 2e-3
      assert np.isfinite(c).all()
      assert (np.abs(c) <= bound * (1 + 1e-5) + 1e-9).all(), (seed, base, np.abs(c / bound).max())
  unbounded = big(learned.init_learned(
      learned.LearnedNetworkConfig(hidden_sizes=[16, 8], window=1, bound_fraction=None),
      muscle_names=MUSCLES, joint_names=JOINTS), 0)
  rng = np.random.default_rng(7)
  terms, terms_orig = _terms(rng), _terms(rng)
  c = (np.asarray(learned.delta_l(unbounded, terms, terms_orig, jnp.zeros((T, NJ))))
       - np.asarray(learned.base_delta_l("ALL-O", terms, terms_orig)))
  assert np.abs(c).max() > 2e-3 + 0.5 * 1e-2  # beyond any bound above: the bound did it


def test_the_fallback_triggers_exactly_outside_the_stored_ranges():
  """Ranges from training features; at use (margin m) a keyframe falls back to ALL-O's Δl
  exactly where some raw feature leaves [lo − m·w, hi + m·w], and sends the network's
  bounded Δl elsewhere."""
  rng = np.random.default_rng(3)
  terms, terms_orig = _terms(rng), _terms(rng)
  theta_ref = jnp.zeros((T, NJ), jnp.float32)
  x = np.asarray(learned.features(terms, terms_orig, theta_ref))  # (B, T, F)
  lo, hi = learned.feature_range(x)
  np.testing.assert_array_equal(lo, x.reshape(-1, x.shape[-1]).min(0))
  cfg = learned.LearnedNetworkConfig(hidden_sizes=[16, 8], window=1)
  lc = _perturbed(learned.init_learned(cfg, muscle_names=MUSCLES, joint_names=JOINTS,
                                       feature_range=(lo, hi)), 1)
  assert lc.spec.has_ranges
  margin = 0.1
  lc = lc.replace(spec=dataclasses.replace(lc.spec, fallback_margin=margin))
  # The training data itself: never outside.
  _, fb = learned.delta_l_and_fallback(lc, terms, terms_orig, theta_ref)
  assert not np.asarray(fb).any()
  # Push Δl_s of muscle 0 at two keyframes: one just inside the widened range, one out.
  width = float(hi[2 * N] - lo[2 * N])  # delta_l_s group starts at 2n (mm)
  edge_mm = float(hi[2 * N]) + margin * width
  poke = np.asarray(terms.delta_l_s).copy()
  poke[0, 2, 0] = 1e-3 * (edge_mm - 0.01 * width)  # inside
  poke[1, 4, 0] = 1e-3 * (edge_mm + 0.01 * width)  # outside
  t2 = terms.replace(delta_l_s=jnp.asarray(poke))
  dl, fb = learned.delta_l_and_fallback(lc, t2, terms_orig, theta_ref)
  x2 = np.asarray(learned.features(t2, terms_orig, theta_ref))
  want = ((x2 < lo - margin * (hi - lo)) | (x2 > hi + margin * (hi - lo))).any(-1)
  np.testing.assert_array_equal(np.asarray(fb), want)
  assert want[1, 4] and not want[0, 2] and want.sum() == 1
  allo = np.asarray(learned.base_delta_l("ALL-O", t2, terms_orig))
  np.testing.assert_array_equal(np.asarray(dl)[1, 4], allo[1, 4])
  assert np.abs(np.asarray(dl)[0, 2] - allo[0, 2]).max() > 0  # the network's there
  # No margin (experiment.compensation.fallback_margin=null): never falls back.
  off = lc.replace(spec=dataclasses.replace(lc.spec, fallback_margin=None))
  assert not np.asarray(learned.delta_l_and_fallback(off, t2, terms_orig, theta_ref)[1]).any()
  # A feature constant in training (zero width, e.g. Δl_e that stayed 0): its spread floors
  # the width, so float noise stays inside and only a real change falls back.
  flat = lc.replace(feature_lo=jnp.zeros_like(lc.feature_lo),
                    feature_hi=jnp.zeros_like(lc.feature_hi),
                    feature_scale=jnp.full_like(lc.feature_scale, 1e-3))
  x0 = jnp.zeros((1, T, lc.spec.n_features))
  assert not np.asarray(learned.outside_training_range(flat, x0 + 1e-5)).any()
  assert np.asarray(learned.outside_training_range(flat, x0 + 1e-3)).all()
  # The run's report: shares per limiter setting, a warning above 20 %.
  rep = learned.fallback_report(lc, np.array([[[True] + [False] * 9],
                                              [[True] * 3 + [False] * 7]]), ["off", "on"])
  assert rep["share"] == {"off": 0.1, "on": 0.3} and rep["warning"]
  # Teachings a run leaves out (non-finite) are not counted.
  keep = np.ones((2, 1), bool)
  assert learned.fallback_report(lc, np.zeros((2, 1, 10), bool), ["off", "on"],
                                 keep)["share"] == {"off": 0.0, "on": 0.0}
  assert rep["message"].startswith("WARNING: LEARNED left its training range")


def test_a_checkpoint_from_before_the_bound_loads_or_is_refused(tmp_path):
  """The committed checkpoint (made before the bound: no ranges, no bound in its spec)
  loads unbounded and never falls back, and the run says so; a checkpoint whose spec
  claims ranges that its state lacks is refused, naming the missing field."""
  old = learned.load_learned(small_configs.ROOT / "docs" / "runs" / "beyond_cpu" /
                             "learn_compensation" / "compensation")
  assert old.spec.bound_fraction is None and not old.spec.has_ranges
  rep = learned.fallback_report(old, None, ["off"])
  assert "no feature ranges" in rep["message"] and "unbounded" in rep["message"]
  lc = _net().replace(feature_lo=jnp.zeros(_net().spec.n_features),
                      feature_hi=jnp.ones(_net().spec.n_features))
  lc = lc.replace(spec=dataclasses.replace(lc.spec, has_ranges=True))
  path = learned.save_learned(tmp_path / "c", lc)
  back = learned.load_learned(path)
  np.testing.assert_array_equal(np.asarray(back.feature_hi), 1.0)
  assert back.spec == lc.spec and back.spec.bound_fraction == 0.5
  import orbax.checkpoint as ocp
  state = ocp.PyTreeCheckpointer().restore(path / learned.STATE_DIR)
  del state["feature_lo"]
  import shutil
  shutil.rmtree(path / learned.STATE_DIR)
  ocp.PyTreeCheckpointer().save(path / learned.STATE_DIR, state)
  with pytest.raises(ConfigError, match=r"\['feature_lo'\] missing"):
    learned.load_learned(path)


@pytest.mark.parametrize("override, key", [
    ("experiment.network.hiden_sizes=[8]", "experiment.network.hiden_sizes"),
    ("experiment.network.base=W-H", "experiment.network.base"),
    ("experiment.network.window=-1", "experiment.network.window"),
    ("experiment.training.epochs=0", "experiment.training.epochs"),
    ("experiment.training.learning_rate=0", "experiment.training.learning_rate"),
    ("experiment.training.final_learning_rate_fraction=2", "experiment.training.final_learning_rate_fraction"),
    ("experiment.n_validation=-1", "experiment.n_validation"),
    ("experiment.validation_seed=1", "experiment.validation_seed"),
    ("experiment.training.init_from=/nowhere/compensation", "experiment.training.init_from"),
])
def test_bad_learn_compensation_keys_are_named(override, key):
  with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
    load_config(["experiment=learn_compensation", override])


def test_training_goes_on_from_a_checkpoint_of_the_same_network(tmp_path):
  """``experiment.training.init_from``: the saved weights and feature scale, the stored
  training range widened to the new run's; another network config is refused by key."""
  rng = np.random.default_rng(4)
  f = _net().spec.n_features
  lo, hi = rng.uniform(-2, -1, f), rng.uniform(1, 2, f)
  saved = _perturbed(_net(), 5).replace(
      feature_scale=jnp.asarray(rng.uniform(0.5, 2, f), jnp.float32),
      feature_lo=jnp.asarray(lo, jnp.float32), feature_hi=jnp.asarray(hi, jnp.float32),
      spec=dataclasses.replace(_net().spec, has_ranges=True))
  path = learned.save_learned(tmp_path / "compensation", saved)
  cfg = learned.LearnedNetworkConfig(hidden_sizes=[16, 8], window=1, base="ALL-O")
  fresh = learned.init_learned(cfg, muscle_names=MUSCLES, joint_names=JOINTS,
                               feature_scale=np.ones(f), feature_range=(lo + 0.5, hi + 0.5))
  lc = learn_compensation._continued(str(path), fresh)
  for a, b in zip(jax.tree.leaves((saved.params, saved.feature_scale)),
                  jax.tree.leaves((lc.params, lc.feature_scale)), strict=True):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  np.testing.assert_allclose(lc.feature_lo, lo, rtol=1e-6)
  np.testing.assert_allclose(lc.feature_hi, hi + 0.5, rtol=1e-6)
  assert lc.spec == fresh.spec
  other = learned.init_learned(dataclasses.replace(cfg, window=2), muscle_names=MUSCLES,
                               joint_names=JOINTS)
  with pytest.raises(ConfigError, match=r"experiment\.training\.init_from: .* window=1, "
                     r"experiment\.network gives 2"):
    learn_compensation._continued(str(path), other)
  with pytest.raises(ConfigError, match=r"experiment\.training\.init_from: .*is for muscles"):
    learn_compensation._continued(str(path), learned.init_learned(
        cfg, muscle_names=MUSCLES[::-1], joint_names=JOINTS))
  # Before any compute, from the checkpoint's header: the default network is 128 × 128.
  with pytest.raises(ConfigError, match=r"experiment\.training\.init_from: .*hidden_sizes="
                     r"\[16, 8\], experiment\.network gives \[128, 128\]"):
    load_config(["experiment=learn_compensation", f"experiment.training.init_from={path}"])
  # A checkpoint without ranges takes this run's (its ∓inf would switch the fallback off).
  bare = learned.save_learned(tmp_path / "bare", _perturbed(_net(), 6))
  lc = learn_compensation._continued(str(bare), fresh)
  np.testing.assert_array_equal(lc.feature_lo, fresh.feature_lo)
  assert lc.spec.has_ranges


def test_learn_compensation_config_and_comparison_keys(tmp_path):
  cfg = load_config(["experiment=learn_compensation"])
  assert isinstance(cfg, learn_compensation.LearnCompensationRunConfig)
  e = cfg.experiment
  assert (e.seed, e.validation_seed) == (1, 2)  # the comparison's seed 0 is not trained on
  assert learn_compensation.learn_stages(cfg) == ["load", *TRAIN_STAGES, "teach", "learn", "save"]
  exact = load_config(["experiment=learn_compensation", "experiment.body_model=exact"])
  assert learn_compensation.learn_stages(exact) == ["load", "teach", "learn", "save"]
  # The comparison: LEARNED only with a checkpoint, which must be one.
  with pytest.raises(ConfigError, match=r"experiment\.methods: LEARNED needs "
                     r"experiment\.compensation\.checkpoint"):
    load_config(["experiment.methods=[ALL,LEARNED]"])
  with pytest.raises(ConfigError, match=r"experiment\.compensation\.checkpoint: .* does not "
                     "exist"):
    load_config([f"experiment.compensation.checkpoint={tmp_path / 'none'}"])
  path = learned.save_learned(tmp_path / "compensation", _net())
  c = load_config([f"experiment.compensation.checkpoint={path}"])
  assert comparison.comparison_methods(c.experiment)[-1] == "LEARNED"
  assert comparison.comparison_methods(c.experiment)[:9] == list(c.experiment.methods)
  # The tasks and the demonstrations stage have no measured original to give it.
  with pytest.raises(ConfigError, match=r"\['LEARNED'\] take their terms relative to a "
                     "compensation network"):
    load_config(["experiment=wiping", "experiment.methods=[ALL,LEARNED]"])


def test_the_training_mixture_is_every_combination_of_its_conditions():
  """Issue 34 item 1: the default training mixes force scale {0, 0.5, 1, 2} × K {50, 10}
  N/mm × tendon friction {2, 20} N (limiter off and on), every condition with pushes of
  its own; an axis that is not a traced parameter is named."""
  e = load_config(["experiment=learn_compensation"]).experiment
  points = learn_compensation.training_conditions(e)
  assert len(points) == 16 and e.limiter == [False, True]
  assert {p["experiment.teaching.force_scale"] for p in points} == {0.0, 0.5, 1.0, 2.0}
  assert {p["controller.stiffness"] for p in points} == {5e4, 1e4}
  assert {p["realism.tendon_friction"] for p in points} == {2.0, 20.0}
  assert len({tuple(sorted(p.items())) for p in points}) == 16
  own = load_config(["experiment=learn_compensation", "experiment.conditions=null"]).experiment
  assert learn_compensation.training_conditions(own) == [{}]
  with pytest.raises(ConfigError, match=r"experiment\.conditions\.controller\.stifness: not a "
                     "sweepable parameter"):
    load_config(["experiment=learn_compensation", "experiment.conditions=null",
                 "+experiment.conditions={controller:{stifness:[1e4]}}"])


def test_teaching_sets_of_conditions_concatenate_row_by_row():
  def one(v, n):
    return learned_training.TeachingSet(
        params={"k": np.full((n,), v)}, scenarios={"c": np.full((n, 3, 2), v)},
        theta_data=np.full((n, 3, 2), v), terms={"t": np.full((n, 3), v)},
        terms_orig={"t": np.full((n, 3), -v)}, E_methods=np.full((n, 2), v),
        theta_ref=np.zeros((3, 2)))
  both = learned_training.concatenate([one(1.0, 2), one(2.0, 3)])
  assert both.size == 5
  np.testing.assert_array_equal(both.params["k"], [1, 1, 2, 2, 2])
  np.testing.assert_array_equal(both.terms_orig["t"][:, 0], [-1, -1, -2, -2, -2])
  np.testing.assert_array_equal(both.select(np.array([4])).E_methods, [[2, 2]])
  other = one(3.0, 1).replace(theta_ref=np.ones((3, 2)))
  with pytest.raises(ValueError, match="different original motions"):
    learned_training.concatenate([one(1.0, 1), other])


def test_learning_curve_figure_draws_every_epoch():
  history = [{"epoch": 0, "train_loss_deg": float("nan"), "val_E_deg": 1.0},
             {"epoch": 1, "train_loss_deg": 1.2, "val_E_deg": 0.9},
             {"epoch": 2, "train_loss_deg": 1.0, "val_E_deg": 0.95}]
  fig = learning_curve_figure(history, {"E_ALL_deg": 1.1, "E_NONE_deg": 1.5}, 1)
  lines = fig.axes[0].get_lines()
  assert len(lines) == 2 + 2 + 1  # training, validation, two references, the kept epoch
  np.testing.assert_array_equal(lines[1].get_ydata(), [1.0, 0.9, 0.95])


def test_training_checks_its_settings():
  with pytest.raises(ConfigError, match=r"training\.batch_size"):
    learned_training.train_learned(None, None, None, None,
                                   learned_training.LearnedTrainingConfig(batch_size=0),
                                   spec=None)


# ------------------------------------------------------------- the training run (slow)


LEARN = (["experiment=learn_compensation"]
         + [a for a in SMALL if "n_teachings" not in a and "video" not in a]
         + ["experiment.body_model=exact", "experiment.n_teachings=2",
            "experiment.n_validation=1", "experiment.limiter=[false]",
            "experiment.conditions=null",
            "experiment.training.epochs=6", "experiment.training.batch_size=2",
            "experiment.training.learning_rate=3e-3"])


@pytest.fixture(scope="module")
def learn_run(tmp_path_factory):
  cfg = load_config(LEARN + [f"run.dir={tmp_path_factory.mktemp('learn') / 'run'}"])
  return learn_compensation.run_learn_compensation(cfg, verbose=False)


def _csv(path):
  with open(path) as f:
    return list(csv.DictReader(f))


@pytest.mark.slow  # reverse-mode MJX reproduction: ~2 min of compile on 2 cores
def test_training_overfits_its_teachings_below_all(learn_run):
  path = learn_run
  for name in ("training_curve.csv", "training_curve.png", "metrics.json", runs.COMPLETE):
    assert (path / name).is_file(), name
  m = json.loads((path / "metrics.json").read_text())
  hist = m["training"]["history"]
  assert [h["epoch"] for h in hist] == list(range(7))
  # Finite, non-zero gradients through the reproduction at every step.
  for h in hist[1:]:
    assert h["nonfinite_gradients"] == 0 and np.isfinite(h["grad_norm"]) and h["grad_norm"] > 0
  # Overfitting two teachings: below ALL's E on them (the base, ALL-O, starts there).
  e_all = m["teachings"]["train"]["E_ALL_deg"]
  assert min(h["train_loss_deg"] for h in hist[1:]) < e_all, (hist, e_all)
  rows = _csv(path / "training_curve.csv")
  assert len(rows) == 7 and "val_E_ALL_deg" in rows[0]
  best = m["training"]["best_epoch"]
  assert float(rows[best]["val_E_deg"]) == min(float(r["val_E_deg"]) for r in rows)
  # Epoch 0 is the untrained network: its base method's E on the validation teachings.
  np.testing.assert_allclose(hist[0]["val_E_deg"], m["teachings"]["validation"]["E_ALL-O_deg"],
                             atol=1e-3)


@pytest.mark.slow  # needs the training run
def test_a_comparison_adds_learned_rows_from_the_checkpoint(learn_run, tmp_path):
  ck = learn_run / "compensation"
  header = learned.read_header(ck)
  assert header["trained_on"]["n_teachings"] == 2
  cfg = load_config(SMALL + ["experiment.body_model=exact", "experiment.n_teachings=2",
                             "experiment.seed=2", "experiment.limiter=[false]",
                             "experiment.methods=[ALL,ALL-O,NONE]",
                             f"experiment.compensation.checkpoint={ck}",
                             f"run.dir={tmp_path / 'cmp'}"])
  path = comparison.run_comparison(cfg, verbose=False)
  rows = _csv(path / "E_table.csv")
  assert [r["method"] for r in rows] == ["ALL", "ALL-O", "NONE", "LEARNED"]
  m = json.loads((path / "metrics.json").read_text())
  assert m["compensation"]["trained_on"]["seed"] == 1
  assert m["compensation"]["same_body_model"]  # the same exact body model, by content
  # Seed 2's first teaching is the training run's validation teaching: the same E.
  per = {r["method"]: float(r["E_deg"]) for r in _csv(path / "E_per_teaching.csv")
         if r["teaching"] == "0"}
  best = json.loads((learn_run / "metrics.json").read_text())["training"]
  np.testing.assert_allclose(per["LEARNED"],
                             best["history"][best["best_epoch"]]["val_E_deg"], atol=1e-3)


@pytest.mark.slow  # needs the training run
def test_training_goes_on_where_the_checkpoint_left_off(learn_run, tmp_path):
  """A second run from the first's checkpoint: its epoch 0 is that network (the first
  run's best validation E), and it records where it started."""
  cfg = load_config(LEARN + ["experiment.training.epochs=1",
                             f"experiment.training.init_from={learn_run / 'compensation'}",
                             f"run.dir={tmp_path / 'again'}"])
  path = learn_compensation.run_learn_compensation(cfg, verbose=False)
  first = json.loads((learn_run / "metrics.json").read_text())["training"]
  m = json.loads((path / "metrics.json").read_text())["training"]
  np.testing.assert_allclose(m["history"][0]["val_E_deg"],
                             first["history"][first["best_epoch"]]["val_E_deg"], atol=1e-3)
  assert m["trained_on"]["init_from"] == str(learn_run / "compensation")


def test_the_body_model_is_recognised_by_content():
  a = {"w": np.ones((2, 3), np.float32), "b": np.zeros(3, np.float32)}
  same = {"w": np.ones((2, 3), np.float32), "b": np.zeros(3, np.float32)}
  assert learned.body_model_fingerprint(a) == learned.body_model_fingerprint(same)
  other = {"w": np.ones((2, 3), np.float32), "b": np.full(3, 1e-7, np.float32)}
  assert learned.body_model_fingerprint(a) != learned.body_model_fingerprint(other)
  assert learned.body_model_fingerprint(a) != learned.body_model_fingerprint(
      {"w": np.ones((3, 2), np.float32), "b": np.zeros(3, np.float32)})  # shape counts
