"""The ORACLE (mjx_musc.protocol.oracle): its gradient helpers, and one comparison run with it.

The comparison run is test_comparison's small protocol (4 s = 20 keyframes, 4 teachings,
rollouts in chunks of 5, the exact body model) with the limiter off only; the ORACLE
descends on 2 teachings for 4 steps. Its gradient program (forward + reverse rollout)
compiles once, in the module fixture.
"""

from __future__ import annotations

import csv
import functools
import json
import pathlib
import re
import types

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from mjx_musc import runs
from mjx_musc.protocol import compensation, oracle
from mjx_musc.runners import comparison
from mjx_musc.runners.comparison import ComparisonRunConfig
from mjx_musc.runners.registry import load_config
from mjx_musc.errors import ConfigError
from small_configs import SMALL  # tests/ is on sys.path

ORACLE = ["experiment.body_model=exact", "experiment.oracle.enabled=true",
          "experiment.oracle.n_teachings=2", "experiment.oracle.steps=4",
          "experiment.oracle.batch_size=4", "experiment.limiter=[false]"]
K, STEPS, N_KF, N_JOINTS = 2, 4, 20, 5
PNG = b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------- gradient helpers


def test_finite_cotangent_is_identity_forward_and_zeroes_bad_cotangents():
  x = (jnp.array([1.0, -2.0, 3.0, 4.0]), jnp.array([[0.5, 0.25]]))
  y, vjp = jax.vjp(oracle.finite_cotangent, x)
  for a, b in zip(jax.tree.leaves(y), jax.tree.leaves(x), strict=True):
    np.testing.assert_array_equal(a, b)
  ct = (jnp.array([np.nan, 2.0, np.inf, -np.inf]), jnp.array([[7.0, np.nan]]))
  (back,) = vjp(ct)
  np.testing.assert_array_equal(back[0], [0.0, 2.0, 0.0, 0.0])
  np.testing.assert_array_equal(back[1], [[7.0, 0.0]])
  # Under jit and inside a larger function: finite cotangents pass unchanged.
  f = jax.jit(jax.grad(lambda v: jnp.sum(3.0 * oracle.finite_cotangent(v) ** 2)))
  v = jnp.array([1.0, 2.0])
  np.testing.assert_allclose(f(v), 6.0 * v, rtol=1e-6)
  # A NaN produced downstream (0 · ∞ style) does not reach the input.
  g = jax.grad(lambda v: jnp.sum(jnp.sqrt(oracle.finite_cotangent(v))))(jnp.array([0.0, 4.0]))
  np.testing.assert_array_equal(g, [0.0, 0.25])  # d√v/dv at 0 is inf: zeroed


def test_smooth_error_is_the_reproduction_error_in_radians():
  rng = np.random.default_rng(0)
  theta_data = rng.normal(0.0, 0.3, (3, 2, N_KF, N_JOINTS)).astype(np.float32)
  theta_rep = theta_data + rng.normal(0.0, 0.05, theta_data.shape).astype(np.float32)
  theta_rep[0, 0, :4] = theta_data[0, 0, :4]  # a few exact keyframes: the smoothed corner
  smooth = oracle.smooth_error(jnp.asarray(theta_data), jnp.asarray(theta_rep))
  E = compensation.reproduction_error(theta_data, theta_rep).E
  assert smooth.shape == E.shape == (3, 2)
  np.testing.assert_allclose(np.rad2deg(np.asarray(smooth)), np.asarray(E), atol=1e-4)
  # Identical angles: E = 0 up to the smoothing, and a finite (zero) gradient there,
  # where the plain norm's gradient is 0/0.
  same = oracle.smooth_error(jnp.asarray(theta_data), jnp.asarray(theta_data))
  np.testing.assert_allclose(np.rad2deg(np.asarray(same)), 0.0, atol=1e-4)
  grad = jax.grad(lambda r: jnp.sum(oracle.smooth_error(jnp.asarray(theta_data), r)))(
      jnp.asarray(theta_data))
  assert np.isfinite(np.asarray(grad)).all()
  np.testing.assert_allclose(np.asarray(grad), 0.0, atol=1e-6)
  grad2 = jax.grad(lambda r: jnp.sum(oracle.smooth_error(jnp.asarray(theta_data), r)))(
      jnp.asarray(theta_rep))
  assert np.isfinite(np.asarray(grad2)).all() and np.abs(np.asarray(grad2)).max() > 0


@pytest.mark.parametrize("kw, field", [({"steps": 0}, "oracle.steps"),
                                       ({"learning_rate_mm": 0.0}, "oracle.learning_rate_mm"),
                                       ({"learning_rate_mm": -1.0}, "oracle.learning_rate_mm")])
def test_settings_reject_bad_values(kw, field):
  """Checked by the descent before any compute (no body, no data needed)."""
  with pytest.raises(ConfigError, match=re.escape(field)):
    oracle.fit_delta_l(None, None, None, np.zeros((1, 2, 3)), None, spec=None,
                       settings=oracle.OracleSettings(**kw))


def test_oracle_reproduction_checks_its_arguments():
  """The guards come before any compute (a stand-in result is enough)."""
  result = types.SimpleNamespace(theta_rep=np.zeros((1, 4, 3, N_KF, N_JOINTS)))
  methods = compensation.get_methods(["ALL", "THETA"])
  kw = dict(key=jax.random.PRNGKey(0), spec=None, settings=oracle.OracleSettings())
  for k in (0, 5):
    with pytest.raises(ConfigError, match=r"oracle\.n_teachings must be in \[1, 4\]"):
      oracle.oracle_reproduction(None, None, result, None, methods, model=None, nominal=None,
                                 n_teachings=k, **kw)


# --------------------------------------------------------------------- comparison run


@pytest.fixture(scope="module")
def oracle_call(tmp_path_factory):
  """The run, and the arguments its ORACLE stage passed to ``oracle_reproduction``."""
  cfg = load_config(SMALL + ORACLE + [f"run.dir={tmp_path_factory.mktemp('oracle') / 'run'}"])
  assert isinstance(cfg, ComparisonRunConfig) and cfg.experiment.oracle.enabled
  calls, fits = [], []
  real, real_fit = oracle.oracle_reproduction, oracle.fit_delta_l

  def spy(*args, **kwargs):
    calls.append((args, kwargs))
    return real(*args, **kwargs)

  def spy_fit(*args, **kwargs):
    fits.append((args, kwargs, real_fit(*args, **kwargs)))
    return fits[-1][2]

  with pytest.MonkeyPatch.context() as mp:
    mp.setattr(oracle, "oracle_reproduction", spy)
    mp.setattr(oracle, "fit_delta_l", spy_fit)
    path = comparison.run_comparison(cfg, verbose=False)
  assert len(calls) == 1 and len(fits) == 1
  return path, calls[0], fits[0]


@pytest.fixture(scope="module")
def oracle_run(oracle_call):
  return oracle_call[0]


def _csv(path):
  with open(path) as f:
    return list(csv.DictReader(f))


@pytest.mark.slow  # the ORACLE run: its reverse-mode rollout program compiles for ~4 min on 2 cores
def test_run_writes_the_oracle_files(oracle_run):
  path = oracle_run
  for name in ("oracle_table.csv", "oracle_paired.csv", "oracle.npz", "oracle.png",
               runs.COMPLETE):
    assert (path / name).is_file(), name
  assert not (path / runs.FAILED).exists()
  assert (path / "oracle.png").read_bytes()[:8] == PNG
  names = list(load_config(SMALL).experiment.methods)
  rows = _csv(path / "oracle_table.csv")
  assert [(r["limiter"], r["method"]) for r in rows] == [("off", m) for m in names + ["ORACLE"]]
  for r in rows:
    assert int(r["n"]) == K and np.isfinite(float(r["mean_deg"]))
  paired = _csv(path / "oracle_paired.csv")
  assert [r["method"] for r in paired] == names
  assert {r["reference"] for r in paired} == {"ORACLE"}

  z = runs.load_npz(path / "oracle.npz")
  assert list(z["methods"]) == names
  assert z["E"].shape == (1, K) and z["E_methods"].shape == (1, K, len(names))
  assert z["loss"].shape == (1, K, STEPS) and z["start_method"].shape == (1, K)
  assert z["delta_l"].shape[:3] == (1, K, N_KF)
  assert z["theta_rep"].shape == (1, K, N_KF, N_JOINTS)
  assert z["E_series"].shape == (1, K, N_KF)
  assert z["kept_start"].shape == (1, K) and z["kept_start"].dtype == bool
  assert z["delta_l_start"].shape == z["delta_l"].shape
  assert z["valid"].all()
  # The table's ORACLE row is the mean of its per-teaching E; the methods' E are the run's.
  np.testing.assert_allclose(float(rows[-1]["mean_deg"]), z["E"].mean(), rtol=1e-5)
  rep = runs.load_npz(path / "reproduction.npz")
  np.testing.assert_array_equal(z["E_methods"], rep["E"][:, :K])


@pytest.mark.slow  # the ORACLE run: its reverse-mode rollout program compiles for ~4 min on 2 cores
def test_oracle_beats_where_it_started(oracle_run):
  z = runs.load_npz(oracle_run / "oracle.npz")
  names = list(z["methods"])
  start = z["start_method"]
  # It starts from the best of the methods on each teaching.
  np.testing.assert_array_equal(start, z["E_methods"].argmin(-1))
  e_start = np.take_along_axis(z["E_methods"], start[..., None], axis=-1)[..., 0]  # (1, K)
  loss = z["loss"]
  assert np.isfinite(loss).all()
  # The first iterate is the start method's Δl: the same E up to float rounding between
  # the gradient program and the methods' rollout program, which a sensitive reproduction
  # amplifies. Measured (2026-12-17, 2-core AMD EPYC CPU; this run, and it rerun with the
  # descent in chunks of 1, the rollouts in chunks of 4, and XLA on one thread:
  # XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1):
  # teaching 0 within 8.9e-6°, teaching 1 by 2e-5°, 0.25°, 0.04° and 0.12°. So: teaching
  # 0 tight (1e-4°, 11×), which a systematic difference between the programs (noise
  # draws, limiter, commands) would break; every teaching within 0.75° (3×).
  np.testing.assert_allclose(loss[..., 0, 0], e_start[..., 0], atol=1e-4)
  np.testing.assert_allclose(loss[..., 0], e_start, atol=0.75)
  # The descent keeps its best iterate (OracleFit.best is loss.min), and a gradient that
  # points downhill finds one below the start within the steps (a zero or wrong-signed
  # gradient does not; measured gains 0.064–0.35° in the four runs above). Not asserted:
  # that the first step descends. Adam's first step moves every entry by the step size
  # against its gradient's sign, which need not descend: on teaching 1 of this run it goes
  # uphill (0.4467° → 0.4522°; the best iterate 0.3387°).
  assert (loss.min(-1) < loss[..., 0]).all(), loss
  # What oracle_reproduction guarantees: the best iterate, measured again by the methods'
  # rollout program, replaces the start only where that puts it below the start method's
  # E; elsewhere (kept_start) the ORACLE is that method's own reproduction. Whether the
  # descent's gain survives the other program's rounding is not guaranteed (with the
  # rollouts in chunks of 4, teaching 1 kept its start), so neither is E < the start's E.
  kept = z["kept_start"]
  assert (z["E"] <= e_start).all(), (z["E"], e_start)
  assert (z["E"][~kept] < e_start[~kept]).all(), (z["E"], e_start)
  np.testing.assert_allclose(z["E"][kept], e_start[kept], rtol=1e-6)
  np.testing.assert_array_equal(z["delta_l"][kept], z["delta_l_start"][kept])
  assert int(json.loads((oracle_run / "metrics.json").read_text())["oracle"]["kept_start"]) \
      == int(kept.sum())
  # Its E is the smaller of the start's E and the best iterate's measured by the methods'
  # program, so it is the descent's best loss up to the difference between the two
  # programs' E of one Δl, kept start or not: measured up to 0.056° here (the four runs
  # above), up to 0.25° for the first iterate; 0.75° as above.
  np.testing.assert_allclose(z["E"], loss.min(-1), atol=0.75)
  # Its Δl is the start method's moved by Adam: most entries by some, none by more than
  # the steps' sizes add up to (about the step size each, 0.05 mm, before the decay).
  t = runs.load_npz(oracle_run / "teaching.npz")
  terms = compensation.CompensationTerms(
      delta_l_e=t["teaching_delta_l_e"][:, :K], delta_l_h=t["delta_l_h"][:, :K],
      delta_l_s=t["delta_l_s"][:, :K], theta_est=t["theta_est"][:, :K])
  methods = compensation.get_methods(names)
  delta_all = np.asarray(compensation.all_delta_l(methods, terms))  # (M, 1, K, T, n)
  delta_start = np.take_along_axis(delta_all, start[None, ..., None, None], axis=0)[0]
  muscle = np.asarray([not methods[i].joint_based for i in start.ravel()]).reshape(start.shape)
  # A muscle-based start's Δl is its sum of terms (THETA's is CTRL(θ_est) − l_ref).
  np.testing.assert_allclose(z["delta_l_start"][muscle], delta_start[muscle], atol=1e-6)
  moved_mm = 1e3 * np.abs(z["delta_l"] - z["delta_l_start"])
  assert np.isfinite(moved_mm).all() and moved_mm.max() < STEPS * 0.05
  # Where the descent's iterate is the ORACLE (not its first: loss.min < loss[0] above),
  # most entries moved (measured: 80–95 % of them by > 1e-4 mm, in the four runs above).
  if (~kept).any():
    assert (moved_mm[~kept] > 1e-4).mean() > 0.5


@pytest.mark.slow  # the ORACLE run: its reverse-mode rollout program compiles for ~4 min on 2 cores
def test_oracle_is_never_worse_than_the_best_method_on_other_teachings(oracle_call,
                                                                      monkeypatch):
  """Teachings 2 and 3 of the run in the place of 0 and 1 (the same compiled programs: 2
  rows, the same settings; their ORACLE rows draw the load-cell noise of rows 0 and 1,
  the run's E of them was measured under their own). The descent of the second is
  spoiled (its Δl moved 3 mm): there the ORACLE must fall back to the best method's own
  reproduction; on the first it keeps its descent only if the methods' program puts it
  below that method's E. Per teaching, the ORACLE's E is at most the best method's."""
  _, (args, kwargs), _ = oracle_call
  body, params, result, pushes, methods = args
  order = np.array([2, 3, 0, 1])
  sub = lambda tree: jax.tree.map(lambda x: np.asarray(x)[:, order], tree)
  permuted = result.replace(teaching=sub(result.teaching), terms=sub(result.terms),
                            theta_rep=np.asarray(result.theta_rep)[:, order],
                            tension_rep=np.asarray(result.tension_rep)[:, order],
                            error=sub(result.error))
  real_fit = oracle.fit_delta_l

  def spoiled_fit(*a, **k):
    fit = real_fit(*a, **k)
    return fit.replace(delta_l=_with_row(fit.delta_l, 1, 3e-3))

  monkeypatch.setattr(oracle, "fit_delta_l", spoiled_fit)
  res = oracle.oracle_reproduction(body, params, permuted,
                                   jax.tree.map(lambda x: np.asarray(x)[order], pushes),
                                   methods, **kwargs)
  e_methods = np.asarray(permuted.error.E)[:, :K]  # (L, K, M)
  best = e_methods.min(-1)
  np.testing.assert_array_equal(res.start_method, e_methods.argmin(-1))
  assert np.isfinite(res.error.E).all()
  assert (res.error.E <= best + 1e-6).all(), (res.error.E, best)
  kept = res.kept_start
  assert kept[0, 1], "a Δl 3 mm off must lose to the best method"
  np.testing.assert_allclose(res.error.E[kept], best[kept], rtol=1e-6)
  n_lim = e_methods.shape[0]
  theta_best = np.asarray(permuted.theta_rep)[:, :K][
      np.arange(n_lim)[:, None], np.arange(K)[None], res.start_method]  # (L, K, T, nj)
  np.testing.assert_array_equal(res.theta_rep[kept], theta_best[kept])
  np.testing.assert_array_equal(res.delta_l[kept], res.delta_l_start[kept])
  assert (res.error.E[~kept] < best[~kept]).all()


def _with_row(x, row: int, value: float) -> np.ndarray:
  """``x`` with ``value`` added to every entry of ``row``."""
  y = np.asarray(x).copy()
  y[row] += value
  return y


@pytest.mark.slow  # the ORACLE run: its reverse-mode rollout program compiles for ~4 min on 2 cores
def test_metrics_summarise_the_oracle(oracle_run):
  m = json.loads((oracle_run / "metrics.json").read_text())
  o = m["oracle"]
  assert o["n_teachings"] == K and o["steps"] == STEPS
  assert set(o["seconds"]) == {"descent", "evaluation"}
  s = o["summary"]["off"]
  z = runs.load_npz(oracle_run / "oracle.npz")
  assert s["oracle_mean_deg"] == pytest.approx(float(z["E"].mean()), rel=1e-5)
  assert s["best_method"] in list(z["methods"])
  # Per teaching the ORACLE's E is at most its best method's, so its mean is at most the
  # best method's mean (below it where a descent was kept), and at most ALL's.
  assert s["oracle_mean_deg"] <= s["best_method_mean_deg"]
  if not z["kept_start"].all():
    assert s["oracle_mean_deg"] < s["best_method_mean_deg"]
  assert 0 < s["oracle_share_of_ALL"] <= 1
  assert "oracle" in m["stage_s"]


@pytest.mark.slow  # the ORACLE run: its reverse-mode rollout program compiles for ~4 min on 2 cores
def test_an_interrupted_descent_resumes_to_the_same_iterates(oracle_call, tmp_path,
                                                             monkeypatch):
  """The run's descent (4 steps, no state saved) again with a state file, stopped after
  its second step as a killed process would be, then rerun: the rerun starts at step 3
  and ends with the uninterrupted descent's iterates and losses (the same compiled step)."""
  _, _, (args, kwargs, fit) = oracle_call
  path = tmp_path / "state" / "descent.npz"
  real_save, saves = oracle.runs.save_npz, []

  def save_then_stop(p, arrays):
    real_save(p, arrays)
    saves.append(int(np.asarray(arrays["done"]).sum()))
    if len(saves) == 2:
      raise KeyboardInterrupt  # the process killed after step 2 was saved

  with monkeypatch.context() as mp:
    mp.setattr(oracle.runs, "save_npz", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
      oracle.fit_delta_l(*args, **{**kwargs, "state_path": path})
  assert saves == [1, 2]
  z = runs.load_npz(path)
  assert int(z["done"].sum()) == 2 and np.isnan(z["loss"][:, 2:]).all()
  lines = []
  resumed = oracle.fit_delta_l(*args, **{**kwargs, "state_path": path, "say": lines.append})
  assert "resumed" in lines[0] and "2 of 4" in lines[0]
  assert [ln.split(":")[0].split()[-1] for ln in lines[1:]] == ["3/4", "4/4"]
  np.testing.assert_array_equal(resumed.loss, fit.loss)  # the same program, bit for bit
  np.testing.assert_array_equal(resumed.delta_l, fit.delta_l)
  np.testing.assert_array_equal(resumed.best, fit.best)
  assert int(runs.load_npz(path)["done"].sum()) == STEPS  # complete: a rerun recomputes nothing

  # A teaching that came out otherwise on the rerun (row 0 moved 0.01 rad, as a limiter-on
  # teaching recomputed in another GPU call can be): that row goes on from its iterate with its
  # best reset, the other row as before.
  with monkeypatch.context() as mp:
    mp.setattr(oracle.runs, "save_npz", save_then_stop)
    saves.clear()
    with pytest.raises(KeyboardInterrupt):
      oracle.fit_delta_l(*args, **{**kwargs, "state_path": path.with_name("again.npz")})
  theta = np.asarray(args[3]).copy()
  theta[0] += 0.01
  lines = []
  moved = oracle.fit_delta_l(*args[:3], theta, *args[4:],
                             **{**kwargs, "state_path": path.with_name("again.npz"),
                                "say": lines.append})
  assert "1 of 2 rows' teachings differ" in lines[1] and "1 go on" in lines[1], lines
  np.testing.assert_array_equal(moved.loss[1], fit.loss[1])
  np.testing.assert_array_equal(moved.loss[0, :2], fit.loss[0, :2])
  assert (moved.loss[0, 2:] != fit.loss[0, 2:]).all()
  assert moved.best[0] == pytest.approx(float(np.min(moved.loss[0, 2:])), abs=1e-6)


def _saved_state(path, theta, delta, steps=4, lr=0.05, chunk=2, code=None):
  code = oracle.CODE_DIGEST if code is None else code
  runs.save_npz(path, {"format": oracle.STATE_FORMAT, "steps": steps, "learning_rate_mm": lr,
                       "chunk": chunk, "code": np.asarray(code), "theta_data": theta,
                       "delta_init": delta,
                       "loss": np.zeros((2, steps)), "done": np.zeros(1)})


@functools.partial(jax.jit, static_argnames=("spec", "settings"))
def _quadratic_step(model, data0, params, scenarios, theta_data, state, spec, settings):
  """``_descent_step`` with ``E = mean(θ) + Σ (Δl − 1)²`` for the rollout: the same Adam
  and best-iterate bookkeeping, milliseconds instead of a reverse-mode rollout."""
  del model, data0, params, scenarios, spec
  opt = oracle._adam(settings)

  def one(th, st):
    val, g = jax.value_and_grad(lambda d: jnp.mean(th) + jnp.sum((d - 1.0) ** 2))(st.d_mm)
    better = val < st.best_rad
    updates, opt_state = opt.update(g, st.opt_state)
    return oracle.DescentState(
        d_mm=optax.apply_updates(st.d_mm, updates), opt_state=opt_state,
        best_mm=jnp.where(better, st.d_mm, st.best_mm),
        best_rad=jnp.where(better, val, st.best_rad)), val

  return jax.vmap(one)(theta_data, state)


def test_the_host_loop_resumes_chunk_by_chunk(tmp_path, monkeypatch):
  """7 rows in chunks of 2 (the last padded), 3 steps each, cut after chunk 2's first
  step; rerun with row 0's teaching (finished chunk), row 2's (chunk under way) and row 6's
  start (chunk not started) changed: the unchanged rows end exactly as in one uninterrupted
  descent, row 0 keeps its best, row 2 goes on with its best reset, row 6 starts anew."""
  monkeypatch.setattr(oracle, "_descent_step", _quadratic_step)
  monkeypatch.setattr(oracle.simulate, "initial_data", lambda body: None)
  rng = np.random.default_rng(0)
  theta = rng.normal(size=(7, 3, 2)).astype(np.float32)
  delta = rng.normal(0, 1e-3, (7, 3, 4)).astype(np.float32)
  rows = {"x": np.arange(7.0)}
  run = lambda th, d, **kw: oracle.fit_delta_l(types.SimpleNamespace(mjx_model=None), rows,
                                               rows, th, d, spec=None, chunk=2,
                                               settings=oracle.OracleSettings(steps=3), **kw)
  whole = run(theta, delta)
  assert np.isfinite(whole.loss).all() and whole.loss.shape == (7, 3)
  path = tmp_path / "descent.npz"
  real_save, saves = oracle.runs.save_npz, []

  def save_then_stop(p, arrays):
    real_save(p, arrays)
    saves.append(1)
    if len(saves) == 4:
      raise KeyboardInterrupt

  with monkeypatch.context() as mp:
    mp.setattr(oracle.runs, "save_npz", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
      run(theta, delta, state_path=path)
  np.testing.assert_array_equal(runs.load_npz(path)["done"], [3, 1, 0, 0])
  same = run(theta, delta, state_path=path.with_name("copy.npz"))  # a fresh file: new
  np.testing.assert_array_equal(same.loss, whole.loss)
  theta2, delta2 = theta.copy(), delta.copy()
  theta2[0] += 0.1
  theta2[2] += 0.1
  delta2[6] += 1e-3
  lines = []
  got = run(theta2, delta2, state_path=path, say=lines.append)
  assert "3 of 7 rows' teachings differ" in lines[1] and "1 go on" in lines[1], lines
  assert "1 finished keep" in lines[1] and "1 not started" in lines[1], lines
  for r in (1, 3, 4, 5):
    np.testing.assert_array_equal(got.loss[r], whole.loss[r])
    np.testing.assert_array_equal(got.delta_l[r], whole.delta_l[r])
  np.testing.assert_array_equal(got.loss[0], whole.loss[0])  # finished: kept
  assert got.best[0] == whole.best[0]
  assert got.loss[2, 0] == whole.loss[2, 0] and got.loss[2, 1] != whole.loss[2, 1]
  assert got.best[2] == pytest.approx(float(got.loss[2, 1:].min()))  # reset at the resume
  fresh6 = run(theta2[6:], delta2[6:])
  np.testing.assert_allclose(got.loss[6], fresh6.loss[0], rtol=1e-6)
  # The rerun saved its own inputs; against them 4 of 7 rows changed is another problem.
  theta3 = theta2.copy()
  theta3[[1, 3]] += 0.1
  delta3 = delta2.copy()
  delta3[[4, 5]] += 1e-3
  with pytest.raises(ConfigError, match=r"theta_data: 2 of 7 rows differ.*delta_init: 2 of 7"):
    run(theta3, delta3, state_path=path)
  # A cut file (as a copy between machines can leave it): one line, not a traceback.
  path.write_bytes(path.read_bytes()[:100])
  with pytest.raises(ConfigError, match=r"state_dir: .* cannot be read"):
    run(theta, delta, state_path=path)


@pytest.mark.parametrize("change, what", [
    ({"steps": 5}, "steps=5"), ({"chunk": 1}, "chunk=1"),
    ({"code": "0123456789abcdef"}, "made by other code (digest 0123456789abcdef"),
    ({"code": ""}, "made by other code (digest unrecorded"),
    ({"theta": 0.01}, "theta_data: 2 of 2 rows differ, max |difference| 0.01"),
    ({"delta": 1e-4}, "delta_init: 2 of 2 rows differ, max |difference| 0.0001"),
])
def test_a_saved_descent_of_another_problem_is_refused(tmp_path, change, what):
  """Before any compute, naming the config key and what differs."""
  theta, delta = np.zeros((2, 3, N_JOINTS), np.float32), np.zeros((2, 3, 4), np.float32)
  path = tmp_path / "descent.npz"
  _saved_state(path, theta, delta, code=change.get("code"))
  if change.get("code") == "":  # a state from before the digest: no "code" entry
    runs.save_npz(path, {k: v for k, v in runs.load_npz(path).items() if k != "code"})
  settings = oracle.OracleSettings(steps=change.get("steps", 4))
  with pytest.raises(ConfigError, match=r"experiment\.oracle\.state_dir: .*" + re.escape(what)):
    oracle.fit_delta_l(None, None, None, theta + change.get("theta", 0.0),
                       delta + change.get("delta", 0.0), spec=None, settings=settings,
                       chunk=change.get("chunk", 2), state_path=path)


def test_state_path_is_per_run_config():
  """The digest leaves out the run section and the state_dir: a rerun elsewhere finds its
  state; another run (another seed) gets another file."""
  base = SMALL + ORACLE + ["experiment.oracle.state_dir=/tmp/a"]
  path = comparison.oracle_state_path(load_config(base))
  assert path.parent == pathlib.Path("/tmp/a") and re.fullmatch(r"oracle_[0-9a-f]{16}\.npz",
                                                                 path.name)
  assert comparison.oracle_state_path(load_config(base + ["run.dir=/tmp/x"])) == path
  assert comparison.oracle_state_path(load_config(
      base + ["experiment.oracle.state_dir=/tmp/b"])) == pathlib.Path("/tmp/b") / path.name
  assert comparison.oracle_state_path(load_config(base + ["experiment.seed=7"])).name != path.name
  assert comparison.oracle_state_path(load_config(SMALL + ORACLE)) is None


# ----------------------------------------------------------------------- bad configs


@pytest.mark.parametrize("override, field", [
    ("experiment.oracle.n_teachings=0", "experiment.oracle.n_teachings"),
    ("experiment.oracle.n_teachings=5", "experiment.oracle.n_teachings"),
    ("experiment.oracle.steps=0", "experiment.oracle.steps"),
    ("experiment.oracle.learning_rate_mm=0", "experiment.oracle.learning_rate_mm"),
    ("experiment.oracle.learning_rate_mm=-0.1", "experiment.oracle.learning_rate_mm"),
    ("experiment.oracle.batch_size=0", "experiment.oracle.batch_size"),
])
def test_bad_oracle_config_names_the_field(override, field):
  with pytest.raises(ConfigError, match=re.escape(field)):
    load_config(SMALL + ["experiment.oracle.enabled=true", override])


def test_a_state_dir_the_run_would_empty_or_a_file_is_refused(tmp_path):
  base = SMALL + ["experiment.oracle.enabled=true", f"run.dir={tmp_path / 'run'}"]
  with pytest.raises(ConfigError, match=r"experiment\.oracle\.state_dir: .* inside run\.dir"):
    load_config(base + [f"experiment.oracle.state_dir={tmp_path / 'run' / 'state'}"])
  (tmp_path / "file").write_text("")
  with pytest.raises(ConfigError, match=r"experiment\.oracle\.state_dir: .* not a directory"):
    load_config(base + [f"experiment.oracle.state_dir={tmp_path / 'file'}"])
  assert load_config(base + [f"experiment.oracle.state_dir={tmp_path / 'state'}"])


def test_disabled_oracle_is_not_checked():
  cfg = load_config(SMALL + ["experiment.oracle.n_teachings=0", "experiment.methods=[THETA]"])
  assert not cfg.experiment.oracle.enabled
