"""The same muscle-unit law stepped in C MuJoCo and in MJX gives the same trajectory.

:func:`mjx_musc.sim.reference.reference_rollout` steps the body in C MuJoCo (float64,
``mj_step1`` → NumPy muscle law and controller → ``mj_step2``);
:func:`mjx_musc.batch_rollout` steps it in MJX (float32). Over 1 s (5 keyframes, 500
physics steps) on the default arm — a held posture under a 30 N push with realism off
(muscles go slack and taut again), a 30 N push with friction on and load-cell noise
off, a wobbling 25 N push with the default realism (1 N noise, drawn identically), and
an impedance hand — max |MJX − C| stays below (observed maxima on a 2-core x86 CPU,
jax 0.10, mujoco 3.17, in brackets; the tolerances leave a ≥ 8× margin for other
float32 rounding — XLA version, device):

==================  ===========  ============
signal              tolerance    observed
==================  ===========  ============
θ                   2e-4 rad     6.5e-6 rad
q̇                   1e-2 rad/s   1.2e-3 rad/s
tension, f          0.25 N       0.011 N
l (motor side)      5e-6 m       3.1e-7 m
L(θ)                1e-5 m       5.3e-7 m
site position       5e-5 m       2.1e-6 m
external force      5e-3 N       1.9e-4 N
Δl_e (limiter off)  1e-9 m       0
==================  ===========  ============

The external force differs because MJX accumulates ``d.time`` in float32; q̇ most in
the slack case, where the element damping switches on with a jump ``c·ė`` when a
muscle turns taut.

A float32/float64 comparison is only meaningful where the dynamics are continuous:
:func:`test_c_reference_is_well_conditioned` checks that a 1e-9 relative perturbation
of the muscle forces moves the C trajectory by < 1e-5 rad (observed ~5e-11). It
failed, e.g., on the arm of commit 3a75e04, whose ``pronator_quadratus`` insertion lay
on the ``wrist_wrap`` cylinder: its path length jumped between wrapping and not from
step to step (θ moved by ~3e-3 rad under the perturbation, and MJX and C by up to
0.3 rad). Both implementations take the time of step ``i`` as ``i·dt`` (not a float32
running sum), so force windows open on the same step.

The limiter is compared on (case 5) but not engaged (``f_max`` above every tension, so
its branch runs and ``Δl_e`` stays 0); an engaged limiter is C-only (the last posture,
in the batch-vs-single test). Where ``f`` re-crosses ``f_max`` upward with ``Δl_e > 0``,
paper eq. 3 jumps from ``Δl_e`` to ``C_gain·d``, so 0.02 N in a reading moves ``Δl_e``
by millimetres and no two float implementations agree: posture 1 under a (20, 10, −20) N
push with ``f_max`` 60, 80, 120 N gave max |θ_MJX − θ_C| of 0.37, 0.05, 0.06 rad over
1 s; with ``f_max`` 100 N 5e-6 rad in one batch and 1.3e-3 rad (12 N of tension) with
another row's noise draw (2026-12-17). With the limiter not engaged, posture 1 under
that push and this row's noise diverged in MJX between 0.2 and 0.4 s (θ by 0.21 rad,
300 N of tension) where C moves 5e-11 rad under a 1e-9 force perturbation and MJX's
path lengths at its own keyframe postures equal C's: a transient of the float32
sphere-wrap defect (docs/model.md, Rollouts); case 5 holds posture 2 instead. The C backend of the protocol
(:mod:`mjx_musc.sim.rollouts`, ``backend=c``) is this reference, float32 at the end, and is
held to the same tolerances here and in the box and whiteboard scenes.
"""

from __future__ import annotations

import copy
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.model import scenarios
from mjx_musc.sim import compiled_law, human, reference, rollouts

T = 5  # keyframes: 1 s
POSTURES_DEG = [[30, 20, 0, 60, 0], [60, 30, 10, 90, 20], [80, 40, -20, 100, -30],
                [45, 30, 0, 90, 20], [60, 30, 10, 90, 20], [45, 15, 0, 70, 0]]
CASES = ["push30_exact", "push30_realism_no_noise", "wobbly_push_realism_noise",
         "hand_realism_no_noise", "limiter_on_below_f_max_realism_noise"]
N_MJX = len(CASES)  # the last posture (limiter engaged) is C-only

SENSITIVITY = 1e-5  # rad: C's own response to a 1e-9 relative force perturbation
TOL = dict(theta=2e-4, qvel=1e-2, tension=0.25, f=0.25, l=5e-6, tendon_length=1e-5,
           site_pos=5e-5, external_force=5e-3, delta_l_e=1e-9)


def tolerances(i: int) -> dict[str, float]:
  """The tolerances of case ``i`` (the same for every compared case)."""
  return TOL


def _hand_site(body: mm.Body, theta_deg: list[float]) -> np.ndarray:
  d = mujoco.MjData(body.mj_model)
  d.qpos[np.asarray(body.spec.qpos_adr)] = np.deg2rad(theta_deg)
  mujoco.mj_kinematics(body.mj_model, d)
  return d.site_xpos[body.spec.force_site_id].copy()


@pytest.fixture(scope="module")
def cases(body):
  """Scenarios, per-scenario params and the C reference of each (rows 0–4: MJX cases,
  row 4 with the limiter on but f_max above every tension; row 5: limiter engaged by a
  60 N push, C only)."""
  exact = mm.sim_params(body, realism=mm.RealismConfig(enabled=False))
  quiet = mm.sim_params(body, realism=mm.RealismConfig(sensor_noise_std=0.0))
  noisy = mm.sim_params(body)  # default realism: friction and 1 N load-cell noise
  limiter_on = mm.sim_params(body, controller=mm.ControllerConfig(
      limiter=mm.LimiterConfig(enabled=True, f_max=1000.0)))
  limited = mm.sim_params(body, controller=mm.ControllerConfig(
      limiter=mm.LimiterConfig(enabled=True, f_max=100.0)),
      realism=mm.RealismConfig(sensor_noise_std=0.0))
  plist = [exact, quiet, noisy, quiet, limiter_on, limited]
  pushes = [human.constant_push(jnp.array([0.0, 0.0, -30.0]), 0.1, 0.6),
            human.constant_push(jnp.array([20.0, 10.0, -20.0]), 0.0, 0.8),
            human.sample_push_profile(jax.random.PRNGKey(10), horizon=1.0, max_force=30.0,
                                      n_pushes=1, n_wobble=1, duration=(0.6, 0.9),
                                      bandwidth=3.0, wobble_fraction=0.5),
            human.no_push(),
            human.constant_push(jnp.array([20.0, 10.0, -20.0]), 0.0, 0.8),
            human.constant_push(jnp.array([0.0, 0.0, -60.0]), 0.1, 0.8)]
  push = jax.tree.map(lambda *x: jnp.stack(x), *pushes)
  th = jnp.deg2rad(jnp.asarray(POSTURES_DEG, dtype=jnp.float32))
  sc = scenarios.hold_scenarios(body, exact, th, T, pushes=push, seed=7)
  # Row 3: an impedance hand pulls the hand 5 cm forward and 3 cm up, off the step grid.
  goal = _hand_site(body, POSTURES_DEG[3]) + np.array([0.05, 0.0, 0.03])
  hand = human.ImpedanceHand(target=jnp.tile(jnp.asarray(goal, jnp.float32), (T, 1)),
                             stiffness=jnp.asarray(300.0), damping=jnp.asarray(20.0),
                             max_force=jnp.asarray(40.0), start=jnp.asarray(0.101),
                             stop=jnp.asarray(0.701))
  sc = sc.replace(hand=jax.tree.map(lambda a, b: a.at[3].set(b), sc.hand, hand))
  params = jax.tree.map(lambda *x: jnp.stack(x), *plist)
  spec = mm.rollout_spec(body, T)
  refs = [reference.reference_rollout(body, plist[i], jax.tree.map(lambda x: x[i], sc), spec)
          for i in range(len(plist))]
  return dict(scenarios=sc, params=params, plist=plist, spec=spec, refs=refs)


@pytest.fixture(scope="module")
def mjx_rec(body, data0, cases):
  sc = jax.tree.map(lambda x: x[:N_MJX], cases["scenarios"])
  params = jax.tree.map(lambda x: x[:N_MJX], cases["params"])
  rec = mm.batch_rollout(body.mjx_model, data0, params, sc, cases["spec"])
  return jax.tree.map(np.asarray, rec)


def test_reference_rollout_shapes(cases, body):
  """Same field names and shapes as one scenario of the MJX Recording (its speed is
  measured by benchmarks/rollout.py, not here)."""
  rec = cases["refs"][0]
  n, nj = body.n_muscles, len(body.spec.qpos_adr)
  assert rec.theta.shape == (T, nj) and rec.qvel.shape == (T, nj)
  for name in ("l", "f", "tension", "delta_l_e", "tendon_length"):
    assert getattr(rec, name).shape == (T, n), name
  assert rec.site_pos.shape == (T, len(body.spec.record_site_ids), 3)
  assert rec.contact_force.shape == (T, 0) and rec.external_force.shape == (T, 3)
  mm.check_finite(jax.tree.map(lambda x: x[None], rec))
  # The scenarios do what they say: a ~30 N push acts, tensions are realistic.
  assert 25.0 < np.abs(rec.external_force).max() <= 30.01
  assert 50.0 < rec.tension.max() < 400.0
  # The limiter case engages the limiter.
  assert cases["refs"][5].delta_l_e.max() > 1e-3


@pytest.mark.parametrize("i", range(N_MJX), ids=CASES)
def test_mjx_matches_c_reference(mjx_rec, cases, i):
  """max |x_MJX − x_C| over 1 s below the module docstring's tolerances."""
  ref, tol = cases["refs"][i], tolerances(i)
  errors = {name: float(np.abs(getattr(mjx_rec, name)[i] - getattr(ref, name)).max())
            for name in tol}
  bad = {k: (v, tol[k]) for k, v in errors.items() if not v <= tol[k]}
  assert not bad, f"{CASES[i]}: (error, tolerance) {bad}; all errors {errors}"


@pytest.mark.parametrize("i", range(N_MJX), ids=CASES)
def test_c_reference_is_well_conditioned(body, cases, i):
  """A 1e-9 relative perturbation of the muscle forces moves the C trajectory by ≪ TOL.

  If this fails, the dynamics are discontinuous (e.g. a tendon path that jumps between
  wrapping and not) and no float32 simulation can match the float64 one: fix the model
  before reading the MJX-vs-C comparison.
  """
  sc = jax.tree.map(lambda x: x[i], cases["scenarios"])
  perturbed = reference.reference_rollout(body, cases["plist"][i], sc, cases["spec"],
                                          force_perturbation=1e-9)
  change = float(np.abs(perturbed.theta - cases["refs"][i].theta).max())
  assert change < SENSITIVITY, (f"{CASES[i]}: θ moves by {change:.2e} rad under a 1e-9 "
                                "force perturbation: discontinuous dynamics")


def test_mjx_c_cases_exercise_the_law(mjx_rec, cases):
  """Friction, noise, wobble and the hand are actually on in the compared cases."""
  refs = cases["refs"]
  # Noise on: readings differ from the true tension by ~1 N, identically in both.
  dev = np.abs(refs[2].f - refs[2].tension)
  assert 0.2 < dev.mean() < 3.0
  np.testing.assert_allclose(mjx_rec.f[2] - mjx_rec.tension[2], refs[2].f - refs[2].tension,
                             atol=1e-3)
  # Noise off: readings are the tensions.
  np.testing.assert_array_equal(refs[1].f, refs[1].tension)
  # The hand pulls (and has let go by the last keyframe).
  assert np.abs(refs[3].external_force[1:3]).max() > 5.0
  assert np.abs(refs[3].external_force[-1]).max() == 0.0


@pytest.mark.parametrize("law", reference.LAW_MODES[1:])
def test_batch_reference_equals_reference_rollout(body, cases, law):
  """The Batch (2 threads) reproduces the single-MjData rollouts, with the law compiled
  into ``mj_step`` (``muscle_law.c``) and in NumPy between steps. The compiled law's
  libm rounds ``sin``/``tanh`` unlike NumPy's by an ulp, which the engaged limiter
  (row 5) amplifies to ~1e-10 relative (8e-9 N of 39 N observed)."""
  if law == "compiled" and not compiled_law.available():
    pytest.skip(f"no compiled muscle law here: {compiled_law.load()[1]}")
  ref = reference.BatchReference(body, len(cases["plist"]), nthread=2, law=law)
  assert ref.law == law
  rec = ref.rollout(cases["params"], cases["scenarios"], cases["spec"])
  for i, single in enumerate(cases["refs"]):
    for name in mm.Recording.__dataclass_fields__:
      np.testing.assert_allclose(getattr(rec, name)[i], getattr(single, name), rtol=1e-9,
                                 atol=1e-9, err_msg=f"scenario {i}: {name}")
  # A second rollout on the same batch starts afresh.
  again = ref.rollout(cases["params"], cases["scenarios"], cases["spec"])
  np.testing.assert_array_equal(again.theta, rec.theta)


def test_no_c_compiler_means_the_numpy_law_and_says_why(body, tmp_path, monkeypatch):
  """Without a C compiler the C rollouts step the NumPy law (named, with the reason);
  asking for the compiled law then is an error naming why."""
  monkeypatch.setenv("CC", "no-such-cc")
  monkeypatch.setenv("MJX_MUSC_BUILD_DIR", str(tmp_path))
  compiled_law._library.cache_clear()
  try:
    lib, why = compiled_law.load()
    assert lib is None and "no C compiler ('no-such-cc' is not on PATH" in why
    assert rollouts.c_law() == ("numpy", why)
    ref = reference.BatchReference(body, 2, nthread=1)
    assert ref.law == "numpy" and ref.law_note == why
    with pytest.raises(mm.ConfigError, match="law='compiled': .*no C compiler"):
      reference.BatchReference(body, 2, law="compiled")
    assert not list(tmp_path.iterdir())  # nothing half-built left behind
  finally:
    compiled_law._library.cache_clear()  # the next load builds or finds the real library


def test_exact_posture_commands_in_c_equal_mjx(body, default_params):
  """The C backend's exact-model CTRL of held postures (C MuJoCo ``mj_tendon`` /
  ``mj_inverse`` and a float64 FISTA) equals the JAX one (MJX, float32): observed
  ≤ 1.2e-5 m and ≤ 0.03 N at 99.9 % of 4 608 random postures (one posture, whose
  solve had not converged along the tensions CTRL leaves free, ended 70 N apart)."""
  th = np.asarray(scenarios.random_postures(jax.random.PRNGKey(3), body, 64))
  f_min = np.linspace(15.0, 60.0, 64)
  c = scenarios.batch_posture_commands(body, default_params, th, f_min, backend="c")
  j = jax.device_get(scenarios.batch_posture_commands(body, default_params, th, f_min))
  assert all(x.dtype == np.float32 and x.shape == (64, body.n_muscles) for x in c)
  for name, a, b, tol in zip(("l_cmd", "l0", "f_ref"), c, j, (5e-5, 5e-5, 0.1)):
    err = np.abs(a - b).max(-1)
    assert np.isfinite(a).all(), name
    assert np.quantile(err, 0.95) < tol, (name, np.sort(err)[-5:])
  assert np.all(c[2] >= f_min[:, None] - 1e-4)  # f ≥ f_min
  # The scenarios built on them (the demo's and the MAE experiment's C runs): the same
  # rows, commands from C; another engine name is refused.
  hold = {b: scenarios.hold_scenarios(body, default_params, th[:4], 2, f_min=30.0, backend=b)
          for b in ("c", "mjx")}
  np.testing.assert_allclose(hold["c"].commands, hold["mjx"].commands, atol=5e-5)
  np.testing.assert_allclose(hold["c"].l0, hold["mjx"].l0, atol=5e-5)
  np.testing.assert_array_equal(hold["c"].qpos0, hold["mjx"].qpos0)
  with pytest.raises(mm.ConfigError, match="backend: 'auto' is not 'mjx' or 'c'"):
    scenarios.batch_posture_commands(body, default_params, th[:2], backend="auto")


def test_batch_reference_shared_params_and_numpy_noise(body, cases, default_params):
  """Unbatched params broadcast; NumPy noise is seeded, reproducible and of the set σ."""
  sc = jax.tree.map(lambda x: x[:2], cases["scenarios"])
  spec = cases["spec"]
  ref = reference.BatchReference(body, 2, nthread=1, noise="numpy", seed=5)
  a = ref.rollout(default_params, sc, spec)
  b = reference.BatchReference(body, 2, noise="numpy", seed=5).rollout(default_params, sc, spec)
  np.testing.assert_array_equal(a.theta, b.theta)
  dev = a.f - a.tension
  assert 0.5 < dev.std() < 1.5
  with pytest.raises(mm.ConfigError):
    reference.BatchReference(body, 3).rollout(default_params, sc, spec)
  with pytest.raises(mm.ConfigError):
    reference.BatchReference(body, 2, noise="gauss")


def test_numpy_law_matches_jax_functions(body, default_params):
  """The NumPy formulas equal the JAX ones of muscle.py, control.py and human.py."""
  rng = np.random.default_rng(0)
  spec = mm.rollout_spec(body, T)
  B, n = 3, body.n_muscles
  p = jax.tree.map(lambda x: np.broadcast_to(np.asarray(x, np.float64), (B,) + x.shape),
                   default_params)
  p = p.replace(limiter=p.limiter.replace(enabled=np.ones((B, n))))
  law = reference.NumpyLaw.from_params(p, spec)
  p0 = default_params.replace(limiter=default_params.limiter.replace(
      enabled=jnp.ones((n,))))
  e = rng.uniform(-2e-3, 6e-3, (B, n))
  e_rate = rng.uniform(-0.05, 0.05, (B, n))
  check = lambda got, want, **kw: np.testing.assert_allclose(got, np.asarray(want), **kw)
  check(law.muscle_tension(e, e_rate), jax.vmap(mm.muscle_tension, (0, 0, None))(
      e, e_rate, p0.muscle), rtol=1e-4, atol=1e-3)
  l = rng.uniform(0.2, 0.3, (B, n))
  target = l + rng.uniform(-0.02, 0.02, (B, n))
  length = l + rng.uniform(0.0, 0.02, (B, n))
  check(law.motor_step(l, target, length), jax.vmap(
      lambda a, b, c: mm.motor_step(a, b, c, p0.muscle, spec.dt))(l, target, length),
      rtol=0, atol=1e-6)
  dle = rng.uniform(0.0, 3e-4, (B, n))
  f = rng.uniform(50.0, 150.0, (B, n))
  check(law.tension_limiter(dle, f), jax.vmap(mm.tension_limiter, (0, 0, None))(
      dle, f, p0.limiter), rtol=1e-4, atol=1e-9)
  check(law.motor_target(l, dle, f), jax.vmap(mm.motor_target, (0, 0, 0, None))(
      l, dle, f, p0.stiffness), rtol=0, atol=1e-6)
  pushes = jax.vmap(lambda k: human.sample_push_profile(k, horizon=2.0, max_force=40.0))(
      jax.random.split(jax.random.PRNGKey(1), B))
  t = np.array([0.3, 0.9, 1.7])
  check(reference.push_force(reference._np_tree(pushes), t),
        jax.vmap(human.push_force)(pushes, t), rtol=1e-4, atol=1e-3)
  hands = human.ImpedanceHand(
      target=jnp.asarray(rng.normal(size=(B, T, 3)), jnp.float32),
      stiffness=jnp.full((B,), 200.0), damping=jnp.full((B,), 10.0),
      max_force=jnp.full((B,), 30.0), start=jnp.array([0.0, 0.5, 0.0]),
      stop=jnp.full((B,), 1.0))
  pos, vel = rng.normal(size=(B, 3)), rng.normal(size=(B, 3))
  check(reference.hand_force(reference._np_tree(hands), t, pos, vel, 0.2),
        jax.vmap(lambda h, a, b, c: human.hand_force(h, a, b, c, 0.2))(hands, t, pos, vel),
        rtol=1e-4, atol=1e-3)
  keys = np.asarray(rng.normal(size=(B, T, n)))
  for tick in (0, 24, 25, 60, 124):
    check(reference.interpolate_keyframes(keys, tick, 25),
          jax.vmap(lambda k: mm.interpolate_keyframes(k, jnp.asarray(tick), 25))(keys),
          rtol=1e-5, atol=1e-6)


@pytest.mark.slow  # the task scenes in MJX and C (~70 s each on 2 cores); the default arm is checked in the default run
def test_contact_scene_matches():
  """Box scene (MuJoCo contact constraints): MJX, C and the Batch agree, contact forces too.

  Observed: θ 2.7e-6 rad, contact normal force 3e-3 N (of ~170 N) between MJX and C.
  """
  box = mm.load_body(mm.BodyConfig(mjcf="arm_box", contact_geoms=["box"]))
  params = mm.sim_params(box, realism=mm.RealismConfig(sensor_noise_std=0.0))
  spec = mm.rollout_spec(box, T)
  # Elbow at 75°: the hand rests on the box's front face; push it in with 40 N.
  th = jnp.deg2rad(jnp.asarray([[0.0, 10.0, 0.0, 75.0, 0.0]], jnp.float32))
  push = jax.tree.map(lambda x: x[None],
                      human.constant_push(jnp.array([40.0, 0.0, 0.0]), 0.0, 1.0))
  sc = scenarios.hold_scenarios(box, params, th, T, pushes=push)
  single = reference.reference_rollout(box, params, jax.tree.map(lambda x: x[0], sc), spec)
  batch = reference.BatchReference(box, 1).rollout(params, sc, spec)
  rec = jax.tree.map(np.asarray, mm.batch_rollout(box.mjx_model, mm.initial_data(box),
                                                  mm.broadcast_params(params, 1), sc, spec))
  assert single.contact_force.shape == (T, 1) and single.contact_force.min() > 50.0
  # The Batch's compiled law rounds sin/tanh as libm does, the single rollout as NumPy
  # does: equal to ~1e-14 relative, not bit for bit.
  np.testing.assert_allclose(batch.contact_force[0], single.contact_force, rtol=1e-9)
  np.testing.assert_allclose(batch.theta[0], single.theta, rtol=0, atol=1e-9)
  assert np.abs(rec.theta[0] - single.theta).max() < TOL["theta"]
  assert np.abs(rec.contact_force[0] - single.contact_force).max() < 0.25
  assert np.abs(rec.tension[0] - single.tension).max() < TOL["tension"]
  # The protocol's C backend is this reference.
  c = rollouts.batch_rollout_chunks(box, mm.broadcast_params(params, 1), sc, spec, chunk=1,
                                    keep=rollouts.ALL_SIGNALS, backend="c")
  _within(c, rec, 0, {**TOL, "contact_force": 0.25}, "box scene")


# ----------------------------------------------------------------------------------------
# The protocol's C backend (mjx_musc.sim.rollouts, backend=c) against MJX.


def _within(rec_c: dict, rec_mjx, row: int, tol: dict[str, float], what: str) -> None:
  errors = {k: float(np.abs(rec_c[k][row] - np.asarray(getattr(rec_mjx, k))[row]).max())
            for k in tol}
  bad = {k: (v, tol[k]) for k, v in errors.items() if not v <= tol[k]}
  assert not bad, f"{what}: (error, tolerance) {bad}; all errors {errors}"


@pytest.fixture(scope="module")
def c_backend_rec(body, cases):
  return rollouts.batch_rollout_chunks(body, cases["params"], cases["scenarios"],
                                       cases["spec"], chunk=2, keep=rollouts.ALL_SIGNALS,
                                       backend="c")


@pytest.mark.parametrize("i", range(N_MJX), ids=CASES)
def test_c_backend_equals_mjx(mjx_rec, c_backend_rec, i):
  """Every signal the protocol records, ``backend=c`` (chunks of 2, so the rows cross a
  batch boundary) vs MJX, within the module's tolerances; float32 as MJX's."""
  assert set(c_backend_rec) == set(mm.Recording.__dataclass_fields__)
  assert all(v.dtype == np.float32 for v in c_backend_rec.values())
  _within(c_backend_rec, mjx_rec, i, tolerances(i), CASES[i])


def test_c_backend_refuses_what_it_cannot_step(body, cases):
  """A non-Euler integrator (which MJX's rollout would replace by Euler) is an error
  naming it; an unknown backend is an error naming the choices."""
  m = copy.deepcopy(body.mj_model)
  m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
  rk4 = dataclasses.replace(body, mj_model=m)
  args = (cases["params"], cases["scenarios"], cases["spec"])
  with pytest.raises(mm.ConfigError, match="backend=c: the MJCF 'arm' uses the RK4 integrator"):
    rollouts.batch_rollout_chunks(rk4, *args, chunk=8, backend="c")
  # Both backends' rollouts start from a RolloutSpec, which refuses it for MJX too (its
  # physics_step would step Euler whatever the MJCF says).
  with pytest.raises(mm.ConfigError, match=r"body.mjcf: 'arm' uses the RK4 integrator.*"
                     r"backend=mjx and backend=c"):
    mm.rollout_spec(rk4, 5)
  with pytest.raises(mm.ConfigError, match="backend: 'gpu' is not one of mjx, c"):
    rollouts.batch_rollout_chunks(body, *args, chunk=8, backend="gpu")
  assert rollouts.resolve_backend("auto", platform="cpu") == "c"
  assert rollouts.resolve_backend("auto", platform="gpu") == "mjx"


def test_c_backend_reports_a_diverging_scenario(body, cases, tmp_path, monkeypatch):
  """A NaN push drives one row non-finite: C MuJoCo's auto-reset is off, so the row
  records NaN (as MJX's would) and is named, never silently restarted; MuJoCo's warning
  about it writes no MUJOCO_LOG.TXT into the working directory."""
  monkeypatch.chdir(tmp_path)
  sc = cases["scenarios"]
  sc = sc.replace(push=sc.push.replace(mean_force=sc.push.mean_force.at[1].set(jnp.nan)))
  out = rollouts.batch_rollout_chunks(body, cases["params"], sc, cases["spec"], chunk=8,
                                      keep=rollouts.ALL_SIGNALS, backend="c")
  rows, signals = mm.find_nonfinite(rollouts.recording(out))
  assert rows.tolist() == [1] and "theta" in signals
  assert np.isfinite(np.delete(out["theta"], 1, axis=0)).all()
  assert not list(tmp_path.iterdir())


#: Whiteboard scene (pen pressed ~140 N into the board): MJX's float32 contact solve vs C
#: (whose trajectory moves by 1e-11 rad under a 1e-9 force perturbation and not at all
#: with a 1e4× tighter solver) differ by up to 2.9e-4 rad θ, 0.26 N tension, 0.14 mm at
#: the sites, 0.04 N contact force over 1 s (2026-12-17, this CPU): above the free-motion
#: tolerances in θ (1.4×), sites and path lengths, so the scene has its own, ≥ 3× those.
TOL_WHITEBOARD = {**TOL, "theta": 1e-3, "tension": 0.75, "f": 0.75, "l": 2e-5,
                  "tendon_length": 4e-5, "site_pos": 5e-4, "contact_force": 0.25}


@pytest.mark.slow  # the task scenes in MJX and C (~70 s each on 2 cores); the default arm is checked in the default run
def test_whiteboard_scene_backends_agree():
  """The pen held against the whiteboard (contact in every keyframe), default realism:
  no push, 10 N into the board, 10 N sideways; C backend vs MJX, contact forces too."""
  board = mm.load_body(mm.BodyConfig(mjcf="arm_whiteboard", contact_geoms=["whiteboard"],
                                     record_sites=["hand", "pen_tip"]))
  params = mm.broadcast_params(mm.sim_params(board), 3)
  th = jnp.deg2rad(jnp.asarray([[16.6, 13.96, 4.41, 76.84, -5.0]] * 3, jnp.float32))
  push = jax.tree.map(lambda *x: jnp.stack(x), human.no_push(),
                      human.constant_push(jnp.array([10.0, 0.0, 0.0]), 0.0, 1.0),
                      human.constant_push(jnp.array([0.0, 10.0, 0.0]), 0.0, 1.0))
  sc = scenarios.hold_scenarios(board, mm.sim_params(board), th, T, pushes=push, seed=3)
  spec = mm.rollout_spec(board, T)
  c = rollouts.batch_rollout_chunks(board, params, sc, spec, chunk=3,
                                    keep=rollouts.ALL_SIGNALS, backend="c")
  rec = mm.batch_rollout(board.mjx_model, mm.initial_data(board), params, sc, spec)
  assert c["contact_force"].min() > 100.0  # pressed into the board throughout
  for i in range(3):
    _within(c, rec, i, TOL_WHITEBOARD, f"whiteboard row {i}")
