"""Closed-loop rollouts of the default arm: settling, holding, pushes, NaN reports,
batching, determinism and recompilation."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.model import scenarios
from mjx_musc.sim import human, simulate

HOLD_POSTURES_DEG = [[0, 0, 0, 0, 0], [60, 0, 0, 60, 0], [30, 30, 10, 90, 20],
                     [80, 40, -20, 100, -30]]
T_SETTLE = 15  # 3 s


N_RANDOM_HOLD = 12
PEAK = 5  # keyframe at t = 1.2 s: the push (0.2–2.2 s, sin² envelope) peaks, df/dt = 0
PUSH_THETA_DEG = [45.0, 10.0, 0.0, 60.0, 0.0]


def _push_rows(body, params, force, *, f_max=None):
  """A forward-raised arm held without a push (row 0) and under a constant push at the
  hand from 0.2 s for 2 s (row 1)."""
  theta = jnp.deg2rad(jnp.asarray([PUSH_THETA_DEG] * 2))
  push = jax.tree.map(lambda a, b: jnp.stack([a, b]),
                      human.no_push(), human.constant_push(jnp.asarray(force), 0.2, 2.0))
  sc = scenarios.hold_scenarios(body, params, theta, T_SETTLE, pushes=push)
  if f_max is not None:
    params = params.replace(limiter=mm.paper_limiter_params(body.n_muscles, f_max=f_max))
  return sc, mm.broadcast_params(params, 2)


@pytest.fixture(scope="module")
def settle_runs(body, exact_params, default_params, data0):
  """Every 3 s rollout of this file in one batch (one compiled program): the holds, then
  the 30 N push (realism and limiter off) and the 50 N push with the limiter at 150 N."""
  th = jnp.deg2rad(jnp.asarray(HOLD_POSTURES_DEG, dtype=jnp.float32))
  rand = scenarios.random_postures(jax.random.PRNGKey(7), body, N_RANDOM_HOLD)
  th = jnp.concatenate([th, th, rand])
  sc = scenarios.hold_scenarios(body, exact_params, th, T_SETTLE)
  params = jax.tree.map(lambda a, b, c: jnp.concatenate([a, b, c]),
                        mm.broadcast_params(exact_params, 4), mm.broadcast_params(default_params, 4),
                        mm.broadcast_params(exact_params, N_RANDOM_HOLD))
  push30 = _push_rows(body, exact_params, [0.0, 0.0, -30.0])
  push50 = _push_rows(body, exact_params, [0.0, 0.0, -50.0], f_max=150.0)
  cat = lambda *trees: jax.tree.map(lambda *xs: jnp.concatenate(xs), *trees)
  sc_all = cat(sc, push30[0], push50[0])
  rec = mm.batch_rollout(body.mjx_model, data0, cat(params, push30[1], push50[1]), sc_all,
                         mm.rollout_spec(body, T_SETTLE))
  rec = jax.tree.map(np.asarray, rec)
  n = th.shape[0]
  rows = lambda a, b: jax.tree.map(lambda x: x[a:b], rec)
  return {"hold": (th, rows(0, n)),
          "push30": (rows(n, n + 2), np.asarray(push30[0].commands[0, 0])),
          "push50": (rows(n + 2, n + 4), np.asarray(push50[0].commands[0, 0]))}


@pytest.fixture(scope="module")
def hold(settle_runs):
  """Hold postures for 3 s: the fixed postures with realism off (rows 0–3) and at the
  defaults (rows 4–7), then 12 random reachable postures with realism off."""
  return settle_runs["hold"]


def test_settles_and_holds_postures(hold):
  th, rec = hold
  mm.check_finite(rec)
  speed_end = np.abs(rec.qvel[:, -1]).max(axis=1)
  # Exact body: fully settled (deterministic) within 3 s, at every posture; and no
  # oscillation left anywhere in the last second.
  exact = np.r_[0:4, 8:8 + N_RANDOM_HOLD]
  assert (speed_end[exact] < 0.01).all(), speed_end
  assert (np.abs(rec.qvel[exact, -5:]).max(axis=(1, 2)) < 0.01).all()
  err_random = np.rad2deg(np.abs(rec.theta[8:, -1] - th[8:]))
  assert (err_random < 1.0).all(), err_random
  # Realism on: the load-cell noise (1 N) keeps a small jitter; its RMS over the
  # last second stays below the settling threshold.
  rms = np.sqrt((rec.qvel[4:, -5:] ** 2).mean(axis=(1, 2)))
  assert (rms < 0.01).all(), rms
  # Holds the commanded posture against gravity with every muscle taut.
  err = np.rad2deg(np.abs(rec.theta[:8, -1] - th[:8]))
  assert (err[:4] < 1.0).all(), err  # exact model, no friction: within 1°
  assert (err[4:] < 5.0).all(), err  # friction and noise move the equilibrium a little
  assert (rec.tension[:, -5:] > 0).all()


def test_push_loads_the_resisting_muscles(body, exact_params, settle_runs):
  """A 30 N downward push at the hand of a forward-raised arm stretches and loads the
  shoulder and elbow flexors; the motor-side length moves only by stiffness control."""
  rec, l_cmd = settle_runs["push30"]
  names = body.spec.muscle_names
  k = PEAK
  for m in ("deltoid_ant", "biceps", "brachialis"):
    i = names.index(m)
    assert rec.tension[1, k, i] > rec.tension[0, k, i] + 5.0, m
    e_push = rec.tendon_length[1, k, i] - rec.l[1, k, i]
    e_free = rec.tendon_length[0, k, i] - rec.l[0, k, i]
    assert e_push > e_free, m
  assert (rec.delta_l_e == 0).all()  # limiter off
  # l = l_cmd − l_comp(f) = l_cmd + (f − f_bias)/K: exactly where the force is steady
  # (its peak), and within the motor's lag (τ = 20 ms) while it changes.
  K, fb = float(exact_params.stiffness.stiffness[0]), float(exact_params.stiffness.f_bias[0])
  pred = l_cmd[None] + (rec.f[1] - fb) / K
  np.testing.assert_allclose(rec.l[1, PEAK], pred[PEAK], atol=1e-5)
  np.testing.assert_allclose(rec.l[1], pred, atol=2e-4)
  moved = np.abs(rec.l[1, PEAK] - rec.l[0, PEAK]).max()
  assert moved > 5e-4  # the push moved some motor by > 0.5 mm, all of it stiffness control
  # After the push the arm returns (within 0.5°) to where it was held.
  np.testing.assert_allclose(rec.theta[1, -1], rec.theta[0, -1], atol=np.deg2rad(0.5))


def test_push_with_limiter_relaxes_overloaded_muscles(body, exact_params, settle_runs):
  """With the limiter at 150 N a 50 N push overloads the flexors, which relax by Δl_e
  (many mm), and l follows l_cmd + Δl_e − l_comp(f) up to the push's peak within the
  motor's lag (τ·dΔl_e/dt < 1 mm). After the push the arm's fast return can exceed
  the motor current limit, which back-drives the motor: a third, physical path."""
  rec, l_cmd = settle_runs["push50"]
  names = body.spec.muscle_names
  for m in ("deltoid_ant", "biceps"):
    i = names.index(m)
    assert rec.delta_l_e[1, :, i].max() > 5e-3, m  # > 5 mm of relaxation
    assert rec.delta_l_e[0, :, i].max() == 0.0, m  # not overloaded without the push
  K, fb = float(exact_params.stiffness.stiffness[0]), float(exact_params.stiffness.f_bias[0])
  pred = l_cmd[None] + rec.delta_l_e[1] + (rec.f[1] - fb) / K
  np.testing.assert_allclose(rec.l[1, :PEAK + 1], pred[:PEAK + 1], atol=1e-3)


def _pushed_batch(body, default_params, data0):
  key = jax.random.PRNGKey(3)
  sc = scenarios.random_push_scenarios(key, body, default_params, 3, 2, max_force=40.0)
  spec = mm.rollout_spec(body, 2)
  rec = mm.batch_rollout(body.mjx_model, data0, mm.broadcast_params(default_params, 3), sc, spec)
  return key, sc, spec, rec


def test_batched_rollouts_and_scenarios_are_seed_reproducible(body, default_params, data0):
  key, sc, spec, rec = _pushed_batch(body, default_params, data0)
  again = mm.batch_rollout(body.mjx_model, data0, mm.broadcast_params(default_params, 3), sc, spec)
  for a, b in zip(jax.tree.leaves(rec), jax.tree.leaves(again)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  # The same seed gives the same scenarios (and so the same numbers).
  sc2 = scenarios.random_push_scenarios(key, body, default_params, 3, 2, max_force=40.0)
  for a, b in zip(jax.tree.leaves(sc), jax.tree.leaves(sc2)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow  # the unbatched rollout is a program of its own (~25 s on 2 cores); MJX against C row by row stays in the default run (test_reference)
def test_batched_equals_unbatched(body, default_params, data0):
  _, sc, spec, rec = _pushed_batch(body, default_params, data0)
  one = jax.jit(mm.rollout, static_argnames="spec")(
      body.mjx_model, data0, default_params, jax.tree.map(lambda x: x[1], sc), spec=spec)
  # Equal up to float32 reassociation in the batched kernels (the stiff muscle loop
  # amplifies rounding to ~1e-4 of a signal's scale over 0.4 s).
  for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(rec)):
    b = np.asarray(b)[1]
    np.testing.assert_allclose(np.asarray(a), b, rtol=1e-3, atol=3e-4 * max(1.0, np.abs(b).max(initial=0.0)))


def test_changing_traced_parameters_does_not_recompile(body, default_params, data0):
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(0), body, default_params, 3, 2)
  spec = mm.rollout_spec(body, 2)
  run = lambda p: mm.batch_rollout(body.mjx_model, data0, mm.broadcast_params(p, 3), sc, spec)
  jax.block_until_ready(run(default_params))
  n0 = mm.batch_rollout_jit._cache_size()
  p = default_params
  changed = p.replace(
      muscle=p.muscle.replace(grommet_k1=p.muscle.grommet_k1 * 1.3,
                              stiffness_scale=p.muscle.stiffness_scale * 0.9),
      stiffness=p.stiffness.replace(stiffness=p.stiffness.stiffness * 2,
                                    f_bias=p.stiffness.f_bias + 5),
      limiter=mm.paper_limiter_params(body.n_muscles, f_max=80.0, enabled=True),
      realism=p.realism.replace(joint_friction=p.realism.joint_friction * 3),
      force_scale=jnp.asarray(2.0))
  rec = jax.block_until_ready(run(changed))
  assert mm.batch_rollout_jit._cache_size() == n0
  assert not np.allclose(np.asarray(rec.tension), np.asarray(run(default_params).tension))


def test_nan_is_reported_with_its_scenario(body, default_params, data0):
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(0), body, default_params, 3, 2)
  sc = sc.replace(l0=sc.l0.at[1, 4].set(jnp.nan))
  rec = mm.batch_rollout(body.mjx_model, data0, mm.broadcast_params(default_params, 3), sc,
                         mm.rollout_spec(body, 2))
  with pytest.raises(mm.NonFiniteRolloutError) as err:
    mm.check_finite(rec, "test batch")
  assert err.value.scenarios == [1]
  assert "1" in str(err.value) and "test batch" in str(err.value)


@pytest.mark.slow
def test_thousand_random_rollouts_have_no_nan(body, default_params, data0):
  """1 000 rollouts × 4 s, random reachable postures, random pushes up to 50 N."""
  B, T = 1000, 20
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(42), body, default_params, B, T,
                                       max_force=50.0, n_pushes=3)
  rec = mm.batch_rollout(body.mjx_model, data0, mm.broadcast_params(default_params, B), sc,
                         mm.rollout_spec(body, T))
  mm.check_finite(rec, "1000 random rollouts")  # raises naming the scenarios
  peak = np.linalg.norm(np.asarray(rec.external_force), axis=-1).max()
  assert 20.0 < peak <= 50.0 + 1e-3  # the pushes really happened, within the limit


@pytest.mark.slow  # two rollout programs of the same horizon (~90 s on 2 cores)
def test_time_chunks_give_the_same_rollout(body, default_params):
  """A horizon run in segments of 2 keyframes (state carried) = the whole horizon, up to
  float rounding (the segments are other XLA programs than the whole horizon)."""
  # Key 3 with the limiter on at 150 N: row 1 relaxes by Δl_e ≈ 4–19 mm, nonzero at both
  # segment boundaries, so its carry is checked too (rows 0 and 2 stay below f_max).
  # Key 5, used before, holds row 2's shoulder where MJX's float32 sphere wrap of the
  # infraspinatus jumps by ≈15 µm from step to step (and for one step by 12 cm; C MuJoCo
  # in float64 is smooth there): its tension at keyframe 2 moved by 0.16–0.73 N in chunks
  # of 1 or 8 instead of 4 or in segments of 1–3 keyframes, by 158 N with XLA on one
  # thread. Along key 3's rows MJX's tendon lengths stay within 1.4 µm of C MuJoCo's.
  # Rounding spread of key 3's rows (2026-12-17, 2-core AMD EPYC; max over the pairs of
  # 10 runs: the whole horizon in chunks of 1, 4 and 8, segments of 1, 2 and 3 keyframes,
  # XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1 and
  # --xla_cpu_enable_fast_math=false; a row's place in its chunk changes nothing):
  # θ 4.4e-6 rad, f and tension 9.2e-3 N, Δl_e 5.3e-8 m; the tolerances are 11×, 11× and
  # 19× that.
  # A state not carried across segments moves some signal far more (measured on these
  # rows): the tension the load cell reads next recomputed without its damping term,
  # θ by 2.8e-4 rad and Δl_e by 8.9e-6 m; Δl_e, l or q̇ reset, θ by > 0.04 rad; noise
  # drawn by the segment's own tick, f by 4.8 N.
  B, T = 3, 5
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(3), body, default_params, B, T,
                                       max_force=40.0)
  spec = mm.rollout_spec(body, T)
  p = default_params.replace(limiter=mm.paper_limiter_params(body.n_muscles, f_max=150.0))
  pb = mm.broadcast_params(p, B)
  keep = ("theta", "f", "delta_l_e", "tension")
  whole = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=4, keep=keep)
  parts = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=4, keep=keep,
                                        time_chunk=2)
  # The limiter holds row 1 relaxed across both boundaries (after keyframes 1 and 3).
  assert (whole["delta_l_e"][1, [1, 3]].max(axis=-1) > 1e-3).all()
  atol = {"theta": 5e-5, "f": 0.1, "tension": 0.1, "delta_l_e": 1e-6}  # rad, N, N, m
  for k in keep:
    assert whole[k].shape == (B, T) + whole[k].shape[2:]
    np.testing.assert_allclose(parts[k], whole[k], rtol=0, atol=atol[k], err_msg=k)
  with pytest.raises(mm.ConfigError, match="keep: unknown"):
    simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=4, keep=("nope",))


def test_chunks_on_the_default_device_are_uncommitted():
  """batch_rollout_chunks puts a chunk on the default device uncommitted (committed leaves
  through the host), so it runs batch_rollout's program for the same shapes; on another
  single device it commits to it; every signal kept is batch_rollout_jit's program."""
  dev = jax.devices()[0]
  assert simulate.chunk_sharding([dev]) is None
  host, committed = jnp.ones(3), jax.device_put(np.ones(3), dev)
  assert not host.committed and committed.committed
  placed = simulate.place_rows({"a": host, "b": committed}, None)
  assert placed["a"] is host and isinstance(placed["b"], np.ndarray)
  assert jax.device_put(placed["b"]).committed is False
  assert simulate.WholeHorizonProgram(tuple(simulate.Recording.__dataclass_fields__)).every_signal
  assert not simulate.WholeHorizonProgram(("theta",)).every_signal
