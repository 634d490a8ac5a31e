"""The default arm model, scene variants, bring-your-own MJCF, and bad-input errors."""

from __future__ import annotations

import copy
import textwrap

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjx_musc as mm
from mjx_musc.model import body_model, scenarios
from mjx_musc.sim.body import _rest_torque_is_gravity, check_muscle_actuators


def _moment_arms(body, q):
  m = body.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = q
  mujoco.mj_forward(m, d)
  J = np.zeros((m.ntendon, m.nv))
  mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
  return -J[list(body.spec.tendon_ids)]  # joint torque per newton of tension


def test_default_arm_structure(body):
  m = body.mj_model
  assert body.spec.joint_names == ("shoulder_flex", "shoulder_abd", "shoulder_rot",
                                   "elbow_flex", "forearm_rot")
  assert body.n_muscles >= 10 and m.nu == body.n_muscles
  arm_mass = m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "upper_arm"):].sum()
  assert arm_mass == pytest.approx(3.0, abs=0.1)
  # Wrapping over a sphere at the shoulder and a cylinder at the elbow.
  wrapped = {int(m.geom_type[g]) for g in m.wrap_objid[m.wrap_type == mujoco.mjtWrap.mjWRAP_SPHERE]}
  assert wrapped == {int(mujoco.mjtGeom.mjGEOM_SPHERE)}
  assert (m.wrap_type == mujoco.mjtWrap.mjWRAP_CYLINDER).any()
  assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "hand") >= 0
  assert (m.dof_damping > 0).all()
  # Human-sized: hand ≈ 0.58 m below the shoulder with the arm hanging.
  d = mujoco.MjData(m)
  mujoco.mj_forward(m, d)
  hand = d.site_xpos[body.spec.force_site_id]
  assert np.linalg.norm(hand - d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "upper_arm")]) \
      == pytest.approx(0.58, abs=0.02)
  # No constraint rows: limits are soft (JAX penalties) and nothing collides.
  assert not m.jnt_limited.any()
  assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "hand") >= 0


def test_muscles_antagonistic_redundant_and_biarticular(body):
  rng = np.random.default_rng(0)
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  biarticular = set()
  for q in rng.uniform(lo, hi, size=(20, 5)):
    R = _moment_arms(body, q)
    # Every DoF has muscles pulling both ways (antagonism), and several per direction.
    assert ((R > 2e-3).sum(axis=0) >= 2).all() and ((R < -2e-3).sum(axis=0) >= 1).all()
    shoulder = np.abs(R[:, :3]).max(axis=1) > 5e-3
    elbow = np.abs(R[:, 3]) > 5e-3
    biarticular |= {body.spec.muscle_names[i] for i in np.where(shoulder & elbow)[0]}
  assert {"biceps", "triceps_long"} <= biarticular


def test_reachable_postures_are_holdable(body, exact_params):
  """Random postures of the sampling range can be held with 20 N ≤ f ≤ 400 N: the exact
  tension solve balances gravity to within 2 % of |τ| (or 0.05 N·m)."""
  # The exact body model's CTRL with the comparison's settings: the suite's program.
  sol = body_model.exact_body_model(body, exact_params, reg=1e-8).ctrl(
      scenarios.random_postures(jax.random.PRNGKey(1), body, 32))
  tau, res, f = (np.asarray(x) for x in (sol.tau, sol.residual, sol.f_ref))
  res_n, tau_n = np.linalg.norm(res, axis=1), np.linalg.norm(tau, axis=1)
  assert (res_n <= np.maximum(0.02 * tau_n, 0.05)).all(), (res_n, tau_n)
  assert f.min() >= 20.0 - 1e-4 and f.max() < 400.0


def test_holding_torque_is_inverse_dynamics_at_rest(body, exact_params):
  """CTRL's ``τ(θ)`` equals C MuJoCo's ``mj_inverse`` at rest (float32 against float64:
  within 1e-4 N·m + 1e-5 relative). The default arm has nothing to subtract from the bias
  force (no springs, limits or contacts), so τ comes from ``rne`` alone; the task scenes
  (contacts) and an arm with joint springs go through MJX's full inverse dynamics."""
  assert body.spec.rest_torque_is_gravity
  th = np.asarray(scenarios.random_postures(jax.random.PRNGKey(4), body, 6))
  tau = np.asarray(body_model.exact_body_model(body, exact_params, reg=1e-8).ctrl(th).tau)
  m = body.mj_model
  d = mujoco.MjData(m)
  for q, t in zip(th, tau):
    d.qpos[:] = m.qpos0
    d.qpos[list(body.spec.qpos_adr)] = q
    d.qvel[:], d.qacc[:] = 0.0, 0.0
    mujoco.mj_inverse(m, d)
    np.testing.assert_allclose(t, d.qfrc_inverse[list(body.spec.dof_adr)], rtol=1e-5, atol=1e-4)
  assert not mm.load_body(mm.BodyConfig(mjcf="arm_box")).spec.rest_torque_is_gravity
  springy = copy.deepcopy(body.mj_model)
  springy.jnt_stiffness[:] = 1.0
  assert not _rest_torque_is_gravity(springy)


def test_moment_arms_match_finite_differences(body, exact_params):
  """``G = ∂h_l/∂θ`` of the exact body is finite everywhere — also at postures where a
  wrapped path is non-smooth (at a wrap/no-wrap switch ``L`` has a cusp or a jump) and
  autodiff through MJX's wrap gave NaN/inf — and equals central differences of ``L(θ)``
  (float32: within 6e-4 m/rad, moment arms are 1–8 cm/rad) wherever ``L`` is smooth."""
  h_l = body_model.analytic_h_l(body, exact_params)
  f = jnp.full((body.n_muscles,), 30.0)
  both = jax.jit(jax.vmap(lambda th: (body_model.tendon_lengths(body, th),
                                      body_model.muscle_jacobian(h_l, th, f))))
  # Postures (deg) where jacfwd through the wrap gave NaN/inf.
  hard = np.deg2rad(np.array([[0.13, 30.46, 30.65, 109.13, 6.98],
                              [20.67, 15.48, 0.44, 112.3, -28.5],
                              [20.78, 4.03, 25.07, 80.8, -27.19]], np.float32))
  base = np.concatenate([hard, np.asarray(scenarios.random_postures(jax.random.PRNGKey(0),
                                                                    body, 397))])
  nb, nj = base.shape
  eye = np.eye(nj, dtype=np.float32)
  steps = [1e-3, -1e-3, 5e-4, -5e-4]
  probes = np.concatenate([base] + [(base[:, None] + h * eye).reshape(-1, nj) for h in steps])
  L, G = (np.asarray(x) for x in both(jnp.asarray(probes)))
  assert np.isfinite(G).all()
  G0 = G[:nb]
  Ls = [L[nb * (1 + k * nj):nb * (1 + (k + 1) * nj)].reshape(nb, nj, -1) for k in range(4)]
  central = lambda a, b, h: np.swapaxes((a - b) / (2 * h), 1, 2)   # (nb, n, nj)
  coarse, fine = central(Ls[0], Ls[1], 1e-3), central(Ls[2], Ls[3], 5e-4)
  # Smooth near the posture: both step sizes agree (a kink or jump nearby breaks that);
  # float32 differences of L ≈ 0.2 m are good to ≈ 2e-4 m/rad.
  smooth = np.abs(coarse - fine).max(axis=(1, 2)) < 4e-4
  assert smooth.sum() > 300
  assert np.abs(G0 - fine)[smooth].max() < 6e-4


@pytest.mark.slow  # its own EST and h_l programs (~35 s on 2 cores); the exact EST inside the compensation terms is checked by test_teaching's ALL-nearly-exact test
def test_exact_est_inverts_the_static_relation(body, exact_params):
  """``analytic_h_theta`` recovers random postures from ``l = L(θ) − g⁻¹(f)`` at random
  tensions (within 0.01°), batched over leading axes."""
  th = scenarios.random_postures(jax.random.PRNGKey(3), body, 64)
  f = jax.random.uniform(jax.random.PRNGKey(4), (64, body.n_muscles), minval=20, maxval=200)
  h_l = body_model.analytic_h_l(body, exact_params)
  l = jax.jit(h_l)(th, f)  # leading axes are batched, as with the MAE's h_l
  np.testing.assert_allclose(np.asarray(l[5]), np.asarray(jax.jit(h_l)(th[5], f[5])), atol=1e-6)
  est = jax.jit(body_model.analytic_h_theta(body, exact_params))
  got = np.asarray(est(f.reshape(8, 8, -1), l.reshape(8, 8, -1))).reshape(64, -1)
  assert np.rad2deg(np.abs(got - np.asarray(th))).max() < 0.01


def test_tension_solve_on_linear_body():
  """A hand-built linear body (1 joint, 3 muscles): the known answer of the QP."""
  G = jnp.array([[0.02], [-0.03], [0.01]])
  tau = jnp.array([1.0])
  # Minimise (1 + 0.02 f1 − 0.03 f2 + 0.01 f3)² over f ≥ 10: with f1 = f3 = 10 the
  # residual is 1.3 − 0.03 f2, zero at f2 = 43.33 N (the regulariser moves it < 0.01 N).
  f = np.asarray(body_model.tension_solve(G, tau, f_min=10.0, reg=1e-8, iterations=2000))
  np.testing.assert_allclose(f, [10.0, 1.3 / 0.03, 10.0], atol=0.05)


def test_scene_variants_contact_only_with_hand_or_pen():
  for scene, obj, tool in (("arm_box", "box", "hand"), ("arm_whiteboard", "whiteboard", "pen")):
    b = mm.load_body(mm.BodyConfig(mjcf=scene, contact_geoms=[tool]))
    m = b.mj_model
    gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
    can = lambda a, c: bool((m.geom_contype[a] & m.geom_conaffinity[c])
                            or (m.geom_contype[c] & m.geom_conaffinity[a]))
    pairs = {(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, a),
              mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, c))
             for a in range(m.ngeom) for c in range(a + 1, m.ngeom) if can(a, c)}
    assert pairs == {tuple(sorted((tool, obj), key=gid))}, pairs
    assert b.spec.contact_geom_ids == (gid(tool),)


BYO_MJCF = textwrap.dedent("""
  <mujoco model="two_link">
    <option timestep="0.002"/>
    <worldbody>
      <site name="o1" pos="0.03 0 0.05"/><site name="o2" pos="-0.03 0 0.05"/>
      <body name="link">
        <joint name="hinge" type="hinge" axis="0 1 0" range="-90 90" limited="true" damping="0.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="0.5"/>
        <site name="i1" pos="0.02 0 -0.1"/><site name="i2" pos="-0.02 0 -0.1"/>
        <site name="i3" pos="0.03 0 -0.05"/><site name="tip" pos="0 0 -0.3"/>
      </body>
    </worldbody>
    <tendon>
      <spatial name="front"><site site="o1"/><site site="i1"/></spatial>
      <spatial name="back"><site site="o2"/><site site="i2"/></spatial>
      <spatial name="front2"><site site="o1"/><site site="i3"/></spatial>
      <fixed name="coupling"><joint joint="hinge" coef="1"/></fixed>
    </tendon>
    <actuator><motor name="old" tendon="front" gear="1"/></actuator>
  </mujoco>""")


@pytest.fixture(scope="module")
def byo_path(tmp_path_factory):
  p = tmp_path_factory.mktemp("byo") / "two_link.xml"
  p.write_text(BYO_MJCF)
  return str(p)


def test_bring_your_own_mjcf(byo_path):
  cfg = mm.BodyConfig(mjcf=byo_path, force_site="tip", record_sites=["tip"],
                      unit_overrides={"back": {"grommet_k1": 2.0e4}})
  b = mm.load_body(cfg)
  assert b.spec.muscle_names == ("front", "back", "front2")  # spatial tendons only
  m = b.mj_model
  assert m.nu == 3 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "old") < 0
  assert b.unit["grommet_k1"].tolist() == [1.5e4, 2.0e4, 1.5e4]
  rec = _hold_the_link_at_30_degrees(b)  # it simulates
  assert rec.site_pos.shape == (1, 5, 1, 3)


def _hold_the_link_at_30_degrees(b: mm.Body) -> mm.Recording:
  """1 s holding the one-joint link at 30°; asserts it gets there within 2°."""
  p = mm.sim_params(b, realism=mm.RealismConfig(enabled=False))
  sc = scenarios.hold_scenarios(b, p, jnp.deg2rad(jnp.array([[30.0]])), 5)
  rec = mm.batch_rollout(b.mjx_model, mm.initial_data(b), mm.broadcast_params(p, 1), sc,
                         mm.rollout_spec(b, 5))
  mm.check_finite(rec)
  assert abs(float(rec.theta[0, -1, 0]) - np.deg2rad(30.0)) < np.deg2rad(2.0)
  return rec


# A third-party model's defaults: every actuator class an MJCF may give its tendons. Actuators
# added without these fields set would inherit the main class's <muscle> (activation
# dynamics: ctrl −f moves an activation clipped to [0, 1], no tension), and a class's
# <position> or <intvelocity> (bias, integrator) where the loader picked one.
DEFAULTS_MJCF = BYO_MJCF.replace('<option timestep="0.002"/>', """<option timestep="0.002"/>
    <default>
      <muscle ctrllimited="true" ctrlrange="0 1"/>
      <default class="servo"><position kp="80" ctrlrange="-1 1" forcerange="-5 5"/></default>
      <default class="vel"><intvelocity kp="30" actrange="-1 1"/></default>
    </default>""").replace(
        '<actuator><motor name="old" tendon="front" gear="1"/></actuator>',
        """<actuator>
      <muscle name="m_front" tendon="front"/>
      <position name="p_back" class="servo" tendon="back"/>
      <intvelocity name="v_front2" class="vel" tendon="front2"/>
    </actuator>""")


def test_muscle_actuators_ignore_the_mjcf_defaults(tmp_path):
  p = tmp_path / "defaults.xml"
  p.write_text(DEFAULTS_MJCF)
  # The defaults do apply to actuators the file itself declares.
  m0 = mujoco.MjModel.from_xml_path(str(p))
  assert m0.na == 2 and int(m0.actuator_dyntype[0]) == int(mujoco.mjtDyn.mjDYN_MUSCLE)
  b = mm.load_body(mm.BodyConfig(mjcf=str(p), force_site="tip", record_sites=["tip"]))
  m = b.mj_model
  aid = list(b.spec.actuator_ids)
  assert m.nu == 3 and m.na == 0  # the file's three actuators replaced, no activation
  assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in aid] == [
      "muscle:front", "muscle:back", "muscle:front2"]
  np.testing.assert_array_equal(m.actuator_dyntype[aid], int(mujoco.mjtDyn.mjDYN_NONE))
  np.testing.assert_array_equal(m.actuator_biastype[aid], int(mujoco.mjtBias.mjBIAS_NONE))
  np.testing.assert_array_equal(m.actuator_gainprm[aid], [[1.0] + [0.0] * 9] * 3)
  np.testing.assert_array_equal(m.actuator_biasprm[aid], 0.0)
  np.testing.assert_array_equal(m.actuator_ctrllimited[aid], 0)
  np.testing.assert_array_equal(m.actuator_forcelimited[aid], 0)
  np.testing.assert_array_equal(m.actuator_gear[aid], [[1.0, 0, 0, 0, 0, 0]] * 3)
  # ctrl maps to force one to one, whatever the state.
  d = mujoco.MjData(m)
  d.ctrl[:] = [-3.0, -40.0, -250.0]
  mujoco.mj_forward(m, d)
  np.testing.assert_array_equal(d.actuator_force[aid], [-3.0, -40.0, -250.0])
  # And the muscles pull: the link holds 30° for 1 s as it does without the defaults.
  rec = _hold_the_link_at_30_degrees(b)
  assert float(np.asarray(rec.tension).max()) > 1.0


@pytest.mark.parametrize("field, value, match", [
    ("actuator_dyntype", int(mujoco.mjtDyn.mjDYN_MUSCLE), r"dyntype = 4"),
    ("actuator_gainprm", 0.5, r"gainprm"),
    ("actuator_biastype", int(mujoco.mjtBias.mjBIAS_AFFINE), r"biastype"),
    ("actuator_ctrllimited", 1, r"ctrllimited"),
])
def test_muscle_actuator_check_names_the_field(body, field, value, match):
  m = copy.deepcopy(body.mj_model)
  aid = list(body.spec.actuator_ids)
  getattr(m, field)[aid[3]] = value
  with pytest.raises(mm.ConfigError,
                     match=rf"body.mjcf: arm.xml: muscle actuator 'muscle:{body.spec.muscle_names[3]}' .*{match}"):
    check_muscle_actuators(m, aid, "arm.xml")


def test_muscle_actuator_check_runs_the_physics(body):
  # Fields alone can pass where the force does not follow ctrl (here: actuation disabled in
  # the option flags), so the check also runs mj_forward.
  m = copy.deepcopy(body.mj_model)
  aid = list(body.spec.actuator_ids)
  m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
  with pytest.raises(mm.ConfigError, match=r"gives actuator_force 0 for ctrl -1"):
    check_muscle_actuators(m, aid, "arm.xml")


@pytest.mark.parametrize("cfg, match", [
    (dict(muscles=["biceps", "bicep"]), r"body.muscles: unknown tendon 'bicep'.*biceps"),
    (dict(mjcf="/no/such/arm.xml"), r"body.mjcf: file not found: /no/such/arm.xml"),
    (dict(unit=mm.MuscleUnitConfig(grommet_k1=-1.0)), r"body.unit.grommet_k1 must be positive"),
    (dict(unit_overrides={"biceps": {"dyneema_k": 0.0}}), r"body.unit.dyneema_k.*biceps"),
    (dict(unit_overrides={"biceps": {"stiffnes": 1.0}}), r"unit_overrides.biceps: unknown field"),
    (dict(force_site="hnd"), r"body.force_site: unknown site 'hnd'.*hand.*the model's sites: "
                             r"side_front_low, hand, pen_tip, side_ant, .*\(39 in all\)"),
    (dict(contact_geoms=["pen2"]), r"body.contact_geoms: unknown geom.*the model's geoms: torso, "),
    (dict(posture_range={"elbow": [0, 90]}),
     r"body.posture_range: unknown joint 'elbow'.*joints: shoulder_flex, shoulder_abd, "
     r"shoulder_rot, elbow_flex, forearm_rot$"),
])
def test_bad_body_config(cfg, match):
  with pytest.raises(mm.ConfigError, match=match):
    mm.load_body(mm.BodyConfig(**cfg))


def test_non_spatial_muscle_is_rejected(byo_path):
  with pytest.raises(mm.ConfigError, match=r"body.muscles: tendon 'coupling' is not a spatial"):
    mm.load_body(mm.BodyConfig(mjcf=byo_path, force_site="tip", record_sites=[],
                               muscles=["front", "coupling"]))


def test_broken_mjcf_names_the_file(tmp_path):
  p = tmp_path / "broken.xml"
  p.write_text("<mujoco><worldbody><body></mujoco>")
  with pytest.raises(mm.ConfigError, match=r"body.mjcf: cannot load .*broken.xml"):
    mm.load_body(mm.BodyConfig(mjcf=str(p)))


def test_bad_params_and_shapes(body, exact_params, data0):
  with pytest.raises(mm.ConfigError, match=r"controller.stiffness must be > 0"):
    mm.sim_params(body, mm.ControllerConfig(stiffness=-5.0))
  with pytest.raises(mm.ConfigError, match=r"realism.sensor_noise_std must be >= 0"):
    mm.sim_params(body, realism=mm.RealismConfig(sensor_noise_std=-1.0))
  with pytest.raises(mm.ConfigError, match=r"controller.control_period \(0.005\) must be a "
                     r"multiple of the MJCF timestep \(0.002\); nearest valid: 0.004 or 0.008"):
    mm.rollout_spec(body, 2, mm.ControllerConfig(control_period=0.005))
  with pytest.raises(mm.ConfigError, match=r"keyframe_period \(0.21\).*nearest valid: 0.208 or 0.216"):
    mm.rollout_spec(body, 2, mm.ControllerConfig(keyframe_period=0.21))
  sc = scenarios.hold_scenarios(body, exact_params, jnp.zeros((2, 5)), 2)
  spec = mm.rollout_spec(body, 2)
  run = lambda p, s: mm.batch_rollout(body.mjx_model, data0, p, s, spec)
  with pytest.raises(mm.ConfigError, match=r"params.muscle.grommet_k1: shape \(15,\), expected \(2, 15\)"):
    run(exact_params, sc)  # unbatched params
  bad_p = mm.broadcast_params(exact_params, 2)
  bad_p = bad_p.replace(muscle=bad_p.muscle.replace(grommet_k1=jnp.ones((2, 13))))
  with pytest.raises(mm.ConfigError, match=r"params.muscle.grommet_k1: shape \(2, 13\)"):
    run(bad_p, sc)
  with pytest.raises(mm.ConfigError, match=r"scenarios.commands: shape \(2, 3, 15\)"):
    run(mm.broadcast_params(exact_params, 2),
        sc.replace(commands=jnp.zeros((2, 3, 15))))
  with pytest.raises(mm.ConfigError, match=r"scenarios.l0: shape \(2, 12\)"):
    run(mm.broadcast_params(exact_params, 2), sc.replace(l0=jnp.zeros((2, 12))))
