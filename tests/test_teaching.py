"""The teaching/reproduction protocol (mjx_musc.protocol.teaching) with the exact body model.

Every protocol run here has the same shapes (4 teachings × 2 limiter settings, 20
keyframes = 4 s, chunks of 8 rollouts), shared with tests/test_comparison.py, so the
rollout program compiles once per session (and once per cache for the suite).
"""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

import mjx_musc as mm
from mjx_musc.model import body_model, scenarios
from mjx_musc.protocol import compensation, learned, teaching
from mjx_musc.sim import simulate
from mjx_musc.protocol.teaching import MotionConfig
from mjx_musc.errors import ConfigError
from mjx_musc.sim.params import ControllerConfig, LimiterConfig

N_TEACH, N_KF = 4, 20
START = MotionConfig().waypoints[0]


def test_scripted_motion_hits_waypoints_and_holds(body):
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  w = [[0.2] * 5, [0.2] * 5, [0.8] * 5]
  th = teaching.scripted_motion(body, w, [0.0, 1.0, 3.0], n_keyframes=20, keyframe_period=0.2)
  assert th.shape == (20, 5) and th.dtype == np.float32
  frac = (th - lo) / (hi - lo)
  np.testing.assert_allclose(frac[:5], 0.2, atol=1e-6)      # t = 0.2 … 1.0 s: held
  np.testing.assert_allclose(frac[14:], 0.8, atol=1e-6)     # t ≥ 3 s: the last waypoint
  mid = frac[9]                                             # t = 2.0 s: half-way
  np.testing.assert_allclose(mid, 0.5, atol=1e-6)           # min-jerk is symmetric
  assert np.all(np.diff(frac[:, 0]) >= -1e-7)               # monotone between waypoints


JOINTS = r"\['shoulder_flex', 'shoulder_abd', 'shoulder_rot', 'elbow_flex', 'forearm_rot'\]"


@pytest.mark.parametrize("w, t, match", [
    ([[0.5] * 4], [0.0], rf"^experiment.motion.waypoints: expected shape \(W, 5\), a list of "
                         rf"W >= 1 postures with one value per joint {JOINTS}.*got shape \(1, 4\)"),
    ([[0.5] * 5, [0.5]], [0.0, 1.0], r"^experiment.motion.waypoints: expected shape \(W, 5\).*"
                                     r"got \[\[0.5, 0.5, 0.5, 0.5, 0.5\], \[0.5\]\]"),  # ragged
    ([[0.5] * 5, [1.2] * 5], [0.0, 1.0], rf"^experiment.motion.waypoints: values are fractions "
                                         rf"of the posture range of the joints {JOINTS}"),
    ([[0.5] * 5, [0.5] * 5], [1.0, 1.0], r"^experiment.motion.times must increase"),
    ([[0.5] * 5, [0.5] * 5], [0.0], r"^experiment.motion.times: expected 2 times"),
])
def test_scripted_motion_rejects_bad_waypoints(body, w, t, match):
  with pytest.raises(ConfigError, match=match):
    teaching.scripted_motion(body, w, t, n_keyframes=5, keyframe_period=0.2)


def _protocol(body, realism: bool, max_force: float, seed: int, *, f_max: float = 100.0):
  """4 teachings of a held posture under one slow push each (3–4 s, wobble ≤ 0.2 Hz)."""
  ctrl = ControllerConfig(limiter=LimiterConfig(f_max=f_max))
  params = mm.sim_params(body, ctrl, mm.RealismConfig(enabled=realism))
  nominal = mm.sim_params(body, ctrl, mm.RealismConfig(enabled=False))
  model = body_model.exact_body_model(body, nominal, reg=1e-8)
  theta_ref = teaching.scripted_motion(body, [START], [0.0], n_keyframes=N_KF,
                                       keyframe_period=0.2)
  spec = simulate.rollout_spec(body, N_KF, ctrl)
  pushes = scenarios.sample_pushes(jax.random.split(jax.random.PRNGKey(seed), N_TEACH),
                                   N_KF * 0.2, max_force, n_pushes=1, duration=(3.0, 4.0),
                                   bandwidth=0.2)
  methods = compensation.get_methods()
  # C MuJoCo rollouts, the CPU default (MJX equals C: test_reference.py): no MJX program
  # to compile for this file's shapes.
  res = teaching.teach_and_reproduce(body, params, nominal, model, theta_ref, pushes, methods,
                                     key=jax.random.PRNGKey(seed + 1), spec=spec, chunk=8,
                                     backend="c")
  return res, [m.name for m in methods]


@pytest.fixture(scope="module")
def exact_teachings(body):
  # f_max just above the held posture's largest f_ref (73 N): the limiter acts when pushed.
  return _protocol(body, realism=False, max_force=12.0, seed=5, f_max=75.0)


def test_all_is_nearly_exact_with_the_exact_model(exact_teachings):
  """The method is right where its assumptions hold: exact body model, realism off, and
  a quasi-static teaching (a held posture, slow pushes) — ALL reproduces the taught
  posture to within a fifth of the uncompensated error, limiter off and on.

  Faster pushes or ones that slacken antagonists break the static assumptions (the
  recorded ``(f, l)`` of a slack muscle says nothing about its path): with the default
  14 s motion and pushes the exact-model ratio is larger (docs/results.md)."""
  res, names = exact_teachings
  E = res.error.E  # (L, N, M)
  assert np.isfinite(E).all()
  all_, none = names.index("ALL"), names.index("NONE")
  for li in range(2):
    e_all, e_none = E[li, :, all_].mean(), E[li, :, none].mean()
    assert e_none > 0.1, e_none  # the pushes did modify the motion
    assert e_all <= 0.2 * e_none, (li, e_all, e_none)
  # Δl_e is 0 without the limiter: ALL == W-HS, NONE == W-E exactly.
  np.testing.assert_array_equal(E[0, :, all_], E[0, :, names.index("W-HS")])
  np.testing.assert_array_equal(E[0, :, none], E[0, :, names.index("W-E")])
  assert res.teaching["delta_l_e"][1].max() > 0  # the limiter did act when on
  assert res.teaching["delta_l_e"][0].max() == 0


def test_none_reproduces_the_original_motion(exact_teachings):
  """NONE sends the original commands without force: with realism off its reproduction
  is the original motion."""
  res, names = exact_teachings
  rep = res.theta_rep[:, :, names.index("NONE")]
  np.testing.assert_allclose(rep, np.broadcast_to(res.original_theta[0], rep.shape), atol=1e-6)


def test_zero_force_reproduces_within_sensor_noise(body):
  """No push: every muscle-based method reproduces the teaching to within what load-cell
  noise and friction move the arm (realism on, exact model); THETA goes through EST and
  CTRL and is not bound by this."""
  res, names = _protocol(body, realism=True, max_force=0.0, seed=7)
  E = res.error.E
  assert np.isfinite(E).all()
  assert np.abs(res.teaching["external_force"]).max() == 0.0
  # 1 N of load-cell noise is ≈ 0.05 mm of muscle length at ≈ 2·10⁴ N/m, ≈ 0.1° at a
  # 3 cm moment arm: measured 0.02° (NONE: noise only) to 0.09° (ALL also compensates
  # the noise and friction in f_data − f_ref).
  for mi, name in enumerate(names):
    if name != "THETA":
      assert E[:, :, mi].max() < 0.2, (name, E[:, :, mi].max())


def test_the_same_pushes_are_taught_with_the_limiter_off_and_on(exact_teachings):
  res, _ = exact_teachings
  force = res.teaching["external_force"]
  assert np.abs(force).max() > 1.0
  # Same push profiles; the force at the hand differs only through the arm's motion.
  np.testing.assert_allclose(force[0], force[1], atol=0.5)


@struct.dataclass
class LinearBodyModel(body_model.BodyModel):
  """A hand-built linear body model: ``h_l = Gθ − f/k``, EST its least-squares inverse,
  CTRL at a fixed 30 N (its ``l_ref`` holds no stiffness compensation: ``nominal`` says
  whose). ``G`` is traced data."""

  G: jax.Array
  k: float = struct.field(pytree_node=False, default=2e4)

  kind: ClassVar[str] = "linear"

  def h_l(self, theta, f):
    return theta @ self.G.T - f / self.k

  def h_theta(self, f, l):
    return (l + f / self.k) @ jnp.linalg.pinv(self.G).T

  def ctrl_one(self, theta):
    f = jnp.full(self.G.shape[:1], 30.0)
    return body_model.CtrlSolution(l_ref=self.h_l(theta, f), f_ref=f, tau=theta * 0,
                                   G=self.G, residual=theta * 0)


def _linear_model(body, nominal, n: int, nj: int) -> LinearBodyModel:
  rng = np.random.default_rng(0)
  G = jnp.asarray(rng.normal(size=(n, nj)) * 0.03, jnp.float32)
  return LinearBodyModel(body=body, nominal=nominal, settings=body_model.CtrlSettings(), G=G)


#: (muscles, joints, teachings, keyframes) of the linear-body teachings below.
LINEAR_SHAPE = (15, 5, 3, 4)


def _linear_teaching(body, exact_params, seed: int):
  """The linear body model, CTRL of a random motion as the original, and random teaching
  data ``(B, T, n)`` (``f_data``, ``l_data``, ``Δl_e``); the generator, to draw more."""
  n, nj, B, T = LINEAR_SHAPE
  model = _linear_model(body, exact_params, n, nj)
  rng = np.random.default_rng(seed)
  theta_ref = jnp.asarray(rng.uniform(0.2, 0.8, size=(T, nj)), jnp.float32)
  sol = model.ctrl(theta_ref)
  original = teaching.Original(theta_ref=theta_ref, l_ref=sol.l_ref, f_ref=sol.f_ref,
                               qpos0=jnp.zeros(7), l0=sol.l_ref[0])
  f_data = jnp.asarray(30.0 + rng.uniform(0, 50, size=(B, T, n)), jnp.float32)
  l_data = jnp.asarray(sol.l_ref + rng.normal(size=(B, T, n)) * 1e-3, jnp.float32)
  dle = jnp.asarray(rng.uniform(0, 1e-3, size=(B, T, n)), jnp.float32)
  return model, sol, original, f_data, l_data, dle, rng


def test_reproduction_commands_per_method_and_muscle_mask(body, exact_params):
  """``l_ref + Δl`` of each method; masked muscles keep ``l_ref``; THETA is CTRL(θ_est)."""
  n, nj, B, T = LINEAR_SHAPE
  model, sol, original, f_data, l_data, dle, rng = _linear_teaching(body, exact_params, 1)
  methods = compensation.get_methods(["ALL", "W-S", "NONE", "THETA"])
  mask = np.ones(n, np.float32)
  mask[[8, 10]] = 0.0  # biceps, brachialis left out
  rep = teaching.reproduction_commands(methods, model, exact_params, original, l_data,
                                       f_data, dle, muscle_mask=mask)
  c = np.asarray(rep.commands)  # (M, B, T, n)
  assert c.shape == (4, B, T, n)
  terms = rep.terms
  full = terms.delta_l_e + terms.delta_l_h + terms.delta_l_s
  np.testing.assert_allclose(c[0], np.asarray(sol.l_ref + full * mask), atol=1e-7)
  np.testing.assert_allclose(c[1], np.asarray(sol.l_ref + terms.delta_l_s * mask), atol=1e-7)
  np.testing.assert_allclose(c[:3, ..., [8, 10]],
                             np.broadcast_to(np.asarray(sol.l_ref)[..., [8, 10]], (3, B, T, 2)))
  np.testing.assert_array_equal(c[2], np.broadcast_to(np.asarray(sol.l_ref), (B, T, n)))
  np.testing.assert_allclose(c[3], np.asarray(model.ctrl(terms.theta_est).l_ref), atol=1e-7)
  # Δl_s = (f_data − f_ref)/K with K = 50 N/mm.
  np.testing.assert_allclose(np.asarray(terms.delta_l_s),
                             np.asarray((f_data - sol.f_ref) / 5e4), rtol=1e-5)


def test_original_relative_methods_take_the_measured_original(body, exact_params):
  """The -O methods' terms are relative to each row's measured unpushed original
  (``f_orig``, ``Δl_e,orig``): a teaching equal to its original gives ``Δl = 0``; the
  paper's methods are unchanged beside them; without the original they are refused."""
  n, nj, B, T = LINEAR_SHAPE
  model, sol, original, f_data, l_data, dle, rng = _linear_teaching(body, exact_params, 2)
  methods = compensation.get_methods(["ALL", "W-S", "ALL-O", "W-S-O", "W-E-O"])
  assert [m.reference for m in methods] == ["ref", "ref", "orig", "orig", "orig"]
  assert methods[2].terms == methods[0].terms
  paper = np.asarray(teaching.reproduction_commands(methods[:2], model, exact_params, original,
                                                    l_data, f_data, dle).commands)
  # The teaching is its own original: every -O method sends l_ref (up to float32 rounding
  # of h_l(θ, f) − h_l(θ, f) in two fused kernels: < 1 nm).
  same = np.asarray(teaching.reproduction_commands(
      methods, model, exact_params, original, l_data, f_data, dle,
      measured_original=(f_data, dle)).commands)
  np.testing.assert_array_equal(same[:2], paper)
  np.testing.assert_allclose(same[2:], np.broadcast_to(np.asarray(sol.l_ref), (3, B, T, n)),
                             rtol=0, atol=1e-9)
  # Another original: Δl_s = (f_data − f_orig)/K and Δl_e = Δl_e,data − Δl_e,orig.
  f_orig = jnp.asarray(30.0 + rng.uniform(0, 50, size=(B, T, n)), jnp.float32)
  dle_orig = jnp.asarray(rng.uniform(0, 1e-3, size=(B, T, n)), jnp.float32)
  c = np.asarray(teaching.reproduction_commands(
      methods, model, exact_params, original, l_data, f_data, dle,
      measured_original=(f_orig, dle_orig)).commands)
  np.testing.assert_array_equal(c[:2], paper)
  # (commands − l_ref: float32 commands of ≈ 0.3 m carry 3e-8 m of rounding)
  np.testing.assert_allclose(c[3] - np.asarray(sol.l_ref), np.asarray((f_data - f_orig) / 5e4),
                             rtol=1e-4, atol=6e-8)
  np.testing.assert_allclose(c[4] - np.asarray(sol.l_ref), np.asarray(dle - dle_orig),
                             rtol=1e-4, atol=6e-8)
  with pytest.raises(ConfigError, match=r"\['ALL-O', 'W-S-O', 'W-E-O'\] need the measured"):
    teaching.reproduction_commands(methods, model, exact_params, original, l_data, f_data, dle)
  # -T: relative to f_T = CTRL(θ_est).f_ref, the tensions that hold the taught posture.
  taught = compensation.get_methods(["W-S-T", "W-E-T", "THETA"])
  rep = teaching.reproduction_commands(taught, model, exact_params, original, l_data, f_data,
                                       dle)
  f_t = np.asarray(model.ctrl(rep.terms.theta_est.reshape(-1, nj)).f_ref).reshape(B, T, n)
  c = np.asarray(rep.commands)
  np.testing.assert_allclose(c[0] - np.asarray(sol.l_ref), np.asarray((f_data - f_t) / 5e4),
                             rtol=1e-4, atol=6e-8)
  np.testing.assert_array_equal(c[1], np.asarray(sol.l_ref + dle))  # Δl_e: the paper's
  with pytest.raises(ConfigError, match=r"experiment.methods: \['ALL-O'\] take their terms "
                     r"relative to the measured unpushed original \(f_orig\), which the task"):
    compensation.check_paper_references(["ALL", "ALL-O", "ALL-T"], "experiment.methods",
                                        "the task protocol", also=("taught",))
  with pytest.raises(ConfigError, match=r"\['W-H-T'\] take their terms relative to CTRL's"):
    compensation.check_paper_references(["W-H-T"], "experiment.methods", "the ORACLE's start")


def test_learned_sends_its_networks_delta_l(body, exact_params):
  """LEARNED: ``l_ref + Δl_base + s·g_φ(x)`` from the teaching data and the measured
  original (untrained: its base ALL-O's commands); refused without its network or the
  original."""
  n, nj, B, T = LINEAR_SHAPE
  model, sol, original, f_data, l_data, dle, rng = _linear_teaching(body, exact_params, 4)
  f_orig = jnp.asarray(30.0 + rng.uniform(0, 50, size=(B, T, n)), jnp.float32)
  dle_orig = jnp.asarray(rng.uniform(0, 1e-3, size=(B, T, n)), jnp.float32)
  methods = compensation.get_methods(["ALL-O", "LEARNED", "NONE"])
  names = (tuple(body.spec.muscle_names), tuple(body.spec.joint_names))
  net = learned.init_learned(learned.LearnedNetworkConfig(hidden_sizes=[8]),
                             muscle_names=names[0], joint_names=names[1])
  run = lambda lc: teaching.reproduction_commands(
      methods, model, exact_params, original, l_data, f_data, dle,
      measured_original=(f_orig, dle_orig), learned=lc)
  rep = run(net)
  c = np.asarray(rep.commands)
  np.testing.assert_allclose(c[1], c[0], rtol=0, atol=1e-9)
  np.testing.assert_array_equal(c[2], np.broadcast_to(np.asarray(sol.l_ref), (B, T, n)))
  leaves, tree = jax.tree.flatten(net.params)
  moved = net.replace(params=jax.tree.unflatten(tree, [x + 0.05 for x in leaves]))
  terms_orig = teaching.reproduction_commands(  # the -O terms, as LEARNED reads them
      compensation.get_methods(["ALL-O"]), model, exact_params, original, l_data, f_data,
      dle, measured_original=(f_orig, dle_orig)).commands
  want = learned.delta_l(moved, rep.terms, teaching._terms(
      model, exact_params.stiffness, l_data, f_data, f_orig, dle - dle_orig),
      original.theta_ref)
  c2 = np.asarray(run(moved).commands)
  np.testing.assert_allclose(c2[1] - np.asarray(sol.l_ref), np.asarray(want), rtol=1e-4,
                             atol=6e-8)
  np.testing.assert_array_equal(c2[0], np.asarray(terms_orig)[0])
  assert np.abs(c2[1] - c2[0]).max() > 1e-5  # the network moved it
  with pytest.raises(ConfigError, match=r"\['LEARNED'\] need a compensation network"):
    run(None)
  with pytest.raises(ConfigError, match="LEARNED needs the measured unpushed original"):
    teaching.reproduction_commands(methods, model, exact_params, original, l_data, f_data,
                                   dle, learned=net)


def test_each_teaching_row_pairs_with_its_own_original(body, exact_params):
  """teaching_row_originals puts each teaching row (point, limiter, teaching) beside the
  force-free original of its own point and limiter setting (the -O methods' reference)."""
  n_pt, n_teach = 2, 3
  lim = np.asarray([0.0, 1.0], np.float32)
  _, _, original, _, _, _, _ = _linear_teaching(body, exact_params, 3)
  per_point = original.replace(l_ref=jnp.stack([original.l_ref, original.l_ref + 1e-3]),
                               l0=jnp.stack([original.l0, original.l0 + 1e-3]))
  points = mm.broadcast_params(exact_params, n_pt).replace(force_scale=jnp.asarray([1.0, 2.0]))
  pushes = scenarios.sample_pushes(jax.random.split(jax.random.PRNGKey(0), n_teach), 0.8, 30.0,
                                  n_pushes=1, duration=(0.2, 0.4), bandwidth=1.0)
  params, sc = teaching.teaching_batch(per_point, points, pushes, lim, jax.random.PRNGKey(1),
                                       jax.random.PRNGKey(2))
  rows = n_pt * len(lim) * n_teach
  first = lambda x: np.asarray(x).reshape(np.shape(x)[0], -1)[:, 0]
  label = np.stack([first(params.force_scale), first(params.limiter.enabled),
                    first(sc.commands)], axis=-1)  # the row's point, limiter and l_ref
  assert label.shape[0] == rows + n_pt * len(lim)
  paired = teaching.teaching_row_originals(label[rows:], n_teach)
  np.testing.assert_array_equal(paired, label[:rows])
  assert len({tuple(r) for r in label[rows:]}) == n_pt * len(lim)  # every original distinct
