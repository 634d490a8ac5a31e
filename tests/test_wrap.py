"""MJX's float32 tendon wrapping against C MuJoCo: the flip reproduced, the fix measured.

MJX 3.17.0's ``support.wrap_circle`` rejects the correct (near-side) winding of a tendon
over a sphere or cylinder where its straight segment grazes the geom: ``_is_intersect``
decides whether the two tangent segments cross from ``a = num / det`` with ``det`` and
``a − 1`` below float32 rounding there, and the far winding round the geom is taken
(+92 mm on the default arm's 45 mm shoulder sphere). :mod:`mjx_musc.sim.wrap` decides it,
the "no wrap" gate and the arc's side from angles instead (its docstring has the
derivation). The tests (float32 MJX against C MuJoCo's float64):

* the upstream report's minimal model (``docs/upstream_wrap/``): MJX's own function flips
  at some of 4 096 hinge angles within ±2e-4 rad of grazing, the robust one matches C;
* the postures where the 10⁶-posture search (``benchmarks/wrap_agreement.py``) found MJX's
  own function off by > 1 mm (``tests/assets/wrap_flips.npz``, default arm and planar
  arm): the robust one within 1e-4 m of C at every one;
* random and grazing wraps of a sphere and a cylinder, with and without sidesites:
  lengths within 1e-4 m of C;
* differentiability: the JAX derivative of the robust lengths is C's moment arms;
* the patch is in place and refuses an MJX it was not written for.
"""

from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import mjx_musc as mm
from mjx_musc.sim import wrap

ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIPS = ROOT / "tests" / "assets" / "wrap_flips.npz"
REPORT_MJCF = ROOT / "docs" / "upstream_wrap" / "wrap_flip.xml"
PLANAR = ROOT / "tests" / "assets" / "planar_arm.xml"
TOL_M = 1e-4


def _lengths_program(mx: mjx.Model):
  """jit(vmap) of ``qpos → (ten_length, ten_J)``, traced with the wrap in place now."""
  def one(q):
    d = mjx.make_data(mx).replace(qpos=q)
    d = mjx.tendon(mx, mjx.com_pos(mx, mjx.kinematics(mx, d)))
    return d.ten_length, d._impl.ten_J
  return jax.jit(jax.vmap(one))


def _c_lengths(m: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
  d = mujoco.MjData(m)
  out = np.empty((qpos.shape[0], m.ntendon))
  for i, q in enumerate(qpos):
    d.qpos[:] = q
    mujoco.mj_fwdPosition(m, d)
    out[i] = d.ten_length
  return out


def test_sim_import_installs_the_robust_wrap():
  assert wrap.is_installed()
  from mujoco.mjx._src import support
  assert support.wrap_circle is wrap.wrap_circle
  with wrap.upstream():
    assert support.wrap_circle is wrap.UPSTREAM_WRAP_CIRCLE and not wrap.is_installed()
  assert wrap.is_installed()


def test_install_refuses_an_unaudited_mjx(monkeypatch):
  """Another MJX's ``wrap_circle`` (here: a changed audited digest) is not patched blind."""
  monkeypatch.setattr(wrap, "AUDITED_SOURCE_SHA256", "0" * 64)
  with wrap.upstream():
    with pytest.raises(RuntimeError, match="mujoco-mjx 3.17.0.*upstream_wrap"):
      wrap.install()


def test_report_model_flips_in_mjx_and_not_with_the_robust_wrap():
  """The upstream report (docs/upstream_wrap/report.py): one tendon over a sphere, the
  hinge swept across the angle where its straight segment grazes the sphere."""
  m = mujoco.MjModel.from_xml_path(str(REPORT_MJCF))
  d = mujoco.MjData(m)
  lo, hi = 0.0, 0.2  # C: no wrap at lo, wrap at hi
  for _ in range(60):
    mid = 0.5 * (lo + hi)
    d.qpos[0] = mid
    mujoco.mj_fwdPosition(m, d)
    lo, hi = (mid, hi) if d.ten_wrapnum[0] == 2 else (lo, mid)
  angles = 0.5 * (lo + hi) + np.linspace(-2e-4, 2e-4, 4096)[:, None]
  Lc = _c_lengths(m, angles)[:, 0]
  assert np.ptp(Lc) < 1e-4  # C's length is continuous across grazing
  mx = mjx.put_model(m)
  q = jnp.asarray(angles, jnp.float32)
  with wrap.upstream():
    L_up = np.asarray(_lengths_program(mx)(q)[0])[:, 0]
  L_rob = np.asarray(_lengths_program(mx)(q)[0])[:, 0]
  flips = np.abs(L_up - Lc) > 1e-3
  assert flips.sum() >= 1, "MJX's own wrap no longer flips here: re-check docs/upstream_wrap.md"
  assert np.abs(L_up - Lc).max() > 0.05  # the far side: +92 mm
  assert np.abs(L_rob - Lc).max() < 1e-6


@pytest.mark.parametrize("body_name", ["arm", "planar_arm"])
def test_committed_flip_postures_agree_with_c(body_name):
  """Every posture of the 10⁶-posture search where MJX's own wrap was > 1 mm off C."""
  data = np.load(FLIPS)
  rows = data["body"] == body_name
  assert rows.sum() >= 10, f"{FLIPS.name} holds too few {body_name} postures"
  cfg = (mm.BodyConfig() if body_name == "arm" else
         mm.BodyConfig(mjcf=str(PLANAR), force_site="fingertip", record_sites=["fingertip"]))
  body = mm.load_body(cfg)
  m = body.mj_model
  qpos = data["qpos"][rows][:, :m.nq]
  Lc = _c_lengths(m, qpos)
  ids = np.array([m.tendon(str(n)).id for n in data["tendon"][rows]])
  np.testing.assert_allclose(Lc[np.arange(len(ids)), ids], data["length_c"][rows], atol=1e-12)
  assert (np.abs(data["length_upstream"][rows] - data["length_c"][rows]) > 1e-3).all()
  L, _ = _lengths_program(body.mjx_model)(jnp.asarray(qpos, jnp.float32))
  err = np.abs(np.asarray(L, np.float64) - Lc)
  assert err.max() < TOL_M, f"worst {err.max() * 1e3:.3f} mm"


def _zoo(seed: int = 0, n_random: int = 96, n_grazing: int = 96) -> tuple[str, int]:
  """An MJCF of static tendons over a sphere and a cylinder: random site pairs, and
  pairs whose straight segment passes the geom at ``r·(1 + ε)``, ``|ε| ≤ 1e-5`` (the
  grazing case), each with no sidesite or a random one."""
  rng = np.random.default_rng(seed)
  geoms = {"ball": (np.zeros(3), 0.04, "sphere"), "drum": (np.array([0.5, 0.0, 0.0]), 0.03,
                                                           "cylinder")}
  sites, tendons = [], []

  def unit(v):
    return v / np.linalg.norm(v)

  k = 0
  for g, (c, r, kind) in geoms.items():
    for j in range(n_random + n_grazing):
      if j < n_random:
        p0, p1 = (c + unit(rng.normal(size=3)) * r * rng.uniform(1.2, 5.0) for _ in range(2))
      else:
        u = unit(rng.normal(size=3))
        nrm = unit(np.cross(u, rng.normal(size=3)))
        if kind == "cylinder":  # grazing in the cylinder's cross-section (xy)
          u, nrm = unit(np.r_[u[:2], 0.0]), unit(np.r_[nrm[:2], 0.0])
          nrm = unit(nrm - (nrm @ u) * u)
        touch = c + nrm * r * (1 + rng.uniform(-1e-5, 1e-5))
        p0 = touch - u * rng.uniform(0.03, 0.15) + (0, 0, rng.uniform(-0.02, 0.02))
        p1 = touch + u * rng.uniform(0.03, 0.15) + (0, 0, rng.uniform(-0.02, 0.02))
        if kind == "sphere":
          p0, p1 = touch - u * rng.uniform(0.03, 0.15), touch + u * rng.uniform(0.03, 0.15)
      side = ""
      if rng.random() < 0.6:
        sites.append(f'<site name="s{k}" pos="{" ".join(map(str, c + unit(rng.normal(size=3)) * r * 1.5))}"/>')
        side = f' sidesite="s{k}"'
      sites.append(f'<site name="a{k}" pos="{" ".join(map(str, p0))}"/>')
      sites.append(f'<site name="b{k}" pos="{" ".join(map(str, p1))}"/>')
      tendons.append(f'<spatial name="t{k}"><site site="a{k}"/><geom geom="{g}"{side}/>'
                     f'<site site="b{k}"/></spatial>')
      k += 1
  xml = f"""<mujoco><worldbody>
    <geom name="ball" type="sphere" size="0.04" contype="0" conaffinity="0"/>
    <geom name="drum" type="cylinder" pos="0.5 0 0" size="0.03 0.05" contype="0" conaffinity="0"/>
    {''.join(sites)}
    <body><joint type="slide" axis="1 0 0"/><geom size="0.01" mass="1" contype="0" conaffinity="0"/></body>
  </worldbody><tendon>{''.join(tendons)}</tendon></mujoco>"""
  return xml, k


def test_random_and_grazing_wraps_agree_with_c():
  xml, n = _zoo()
  m = mujoco.MjModel.from_xml_string(xml)
  Lc = _c_lengths(m, m.qpos0[None])[0]
  mx = mjx.put_model(m)
  q = jnp.zeros((1, m.nq), jnp.float32)
  L = np.asarray(_lengths_program(mx)(q)[0])[0]
  with wrap.upstream():
    L_up = np.asarray(_lengths_program(mx)(q)[0])[0]
  err = np.abs(L - Lc)
  assert err.max() < TOL_M, f"tendon t{int(np.argmax(err))}: {err.max() * 1e3:.4f} mm"
  # MJX's own function errs in the grazing half (reported, not required: its rounding
  # depends on the XLA build); the robust one by at most float32 resolution.
  print(f"upstream: {int((np.abs(L_up - Lc) > 1e-3).sum())} of {n} wraps > 1 mm off C; "
        f"robust max {err.max() * 1e3:.2e} mm")


def test_robust_lengths_differentiate_to_c_moment_arms():
  """∂L/∂q of the robust lengths by forward-mode autodiff equals C's ``ten_J`` (the
  moment arms that apply the muscle forces), at random postures of the default arm."""
  body = mm.load_body(mm.BodyConfig())
  m, mx = body.mj_model, body.mjx_model
  rng = np.random.default_rng(3)
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  qpos = np.tile(m.qpos0, (16, 1))
  qpos[:, np.asarray(body.spec.qpos_adr)] = lo + (hi - lo) * rng.random((16, lo.size))

  def length(q):
    d = mjx.make_data(mx).replace(qpos=q)
    return mjx.tendon(mx, mjx.com_pos(mx, mjx.kinematics(mx, d))).ten_length

  dL = np.asarray(jax.jit(jax.vmap(jax.jacfwd(length)))(jnp.asarray(qpos, jnp.float32)))
  d = mujoco.MjData(m)
  J = np.empty((m.ntendon, m.nv))
  for i, q in enumerate(qpos):
    d.qpos[:] = q
    mujoco.mj_fwdPosition(m, d)
    mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    np.testing.assert_allclose(dL[i], J, atol=1e-4)  # m/rad (hinges: nq = nv)
