"""Compensation terms and methods (paper §III-C) on hand-built body models."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_musc.protocol import compensation as comp
from mjx_musc.sim.control import StiffnessControlParams
from mjx_musc.errors import ConfigError

N, NJ, T = 3, 2, 4
A = np.array([[0.02, -0.01], [-0.03, 0.0], [0.01, 0.02]], np.float32)  # (n, n_joints)
C = np.array([1e-5, 2e-5, 4e-5], np.float32)                          # compliance, m/N


def h_l(theta, f):  # a linear body: l = L0 + A θ − C f
  return 0.2 + theta @ A.T - C * f


def h_theta(f, l):  # its exact inverse in θ (least squares)
  return (l - 0.2 + C * f) @ np.linalg.pinv(A).T


STIFF = StiffnessControlParams(stiffness=jnp.full((N,), 5e4), f_bias=jnp.full((N,), 10.0))


def _teaching():
  rng = np.random.default_rng(0)
  theta = rng.uniform(-0.5, 0.5, (T, NJ)).astype(np.float32)
  f_ref = rng.uniform(20, 60, (T, N)).astype(np.float32)
  f_data = f_ref + rng.uniform(-10, 40, (T, N)).astype(np.float32)
  l_data = h_l(theta, f_data)
  dle = rng.uniform(0, 1e-3, (T, N)).astype(np.float32)
  return theta, f_ref, f_data, l_data, dle


def test_terms_equal_their_formulas():
  theta, f_ref, f_data, l_data, dle = _teaching()
  terms = comp.compensation_terms(h_l, h_theta, STIFF, l_data=jnp.asarray(l_data),
                                  f_data=jnp.asarray(f_data), f_ref=jnp.asarray(f_ref),
                                  delta_l_e=jnp.asarray(dle))
  np.testing.assert_allclose(terms.theta_est, theta, atol=1e-4)
  # Linear body: Δl_h = −(−C f_data + C f_ref) = C (f_data − f_ref).
  np.testing.assert_allclose(terms.delta_l_h, C * (f_data - f_ref), rtol=1e-3, atol=1e-8)
  # Δl_s = −(−(f_data − f_bias)/K + (f_ref − f_bias)/K) = (f_data − f_ref)/K.
  np.testing.assert_allclose(terms.delta_l_s, (f_data - f_ref) / 5e4, rtol=1e-5, atol=1e-9)
  np.testing.assert_array_equal(terms.delta_l_e, dle)


def test_method_table_and_sums():
  paper = ["ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"]
  assert [m.name for m in comp.get_methods()] == paper
  # Then the twins of every method with terms (the same terms): -O relative to the
  # measured original, -T to CTRL's tensions at θ_est; last the compensation network.
  assert list(comp.METHODS) == (paper + [f"{m}-O" for m in paper[:7]]
                                + [f"{m}-T" for m in paper[:7]] + ["LEARNED"])
  assert comp.METHODS["LEARNED"].reference == "learned" and not comp.METHODS["LEARNED"].terms
  assert all(comp.METHODS[f"{m}-{x}"].terms == comp.METHODS[m].terms
             for m in paper[:7] for x in "OT")
  theta, f_ref, f_data, l_data, dle = _teaching()
  terms = comp.compensation_terms(h_l, h_theta, STIFF, l_data=jnp.asarray(l_data),
                                  f_data=jnp.asarray(f_data), f_ref=jnp.asarray(f_ref),
                                  delta_l_e=jnp.asarray(dle))
  e, h, s = (np.asarray(terms.term(k)) for k in "ehs")
  want = {"ALL": e + h + s, "W-HS": h + s, "W-ES": e + s, "W-HE": h + e, "W-H": h, "W-E": e,
          "W-S": s, "NONE": 0 * e}
  methods = comp.get_methods()
  stacked = np.asarray(comp.all_delta_l(methods, terms))
  assert stacked.shape == (9, T, N)
  for i, m in enumerate(methods):
    if m.joint_based:
      assert m.name == "THETA" and not stacked[i].any()
      with pytest.raises(ConfigError, match="joint-based"):
        comp.method_delta_l(m, terms)
      continue
    np.testing.assert_allclose(comp.method_delta_l(m, terms), want[m.name], rtol=1e-6)
    np.testing.assert_allclose(stacked[i], want[m.name], rtol=1e-6, atol=1e-12)
  mask = np.array([1.0, 0.0, 1.0], np.float32)  # leave muscle 1 out
  masked = np.asarray(comp.method_delta_l(comp.METHODS["ALL"], terms, mask))
  assert not masked[:, 1].any()
  np.testing.assert_allclose(masked[:, 0], want["ALL"][:, 0], rtol=1e-6)
  np.testing.assert_allclose(np.asarray(comp.all_delta_l(methods, terms, mask))[0], masked,
                             rtol=1e-6)


def test_unknown_method_names_it():
  with pytest.raises(ConfigError, match=r"unknown compensation method\(s\) \['W-X'\]"):
    comp.get_methods(["ALL", "W-X"])
  with pytest.raises(ConfigError, match="twice"):
    comp.get_methods(["ALL", "ALL"])
  assert [m.name for m in comp.get_methods(["NONE", "ALL"])] == ["NONE", "ALL"]


def test_reproduction_error_hand_computed():
  data = np.zeros((2, 3, 2), np.float32)          # (teachings, T, joints)
  rep = np.zeros_like(data)
  rep[0, :, 0] = np.deg2rad([3.0, 0.0, 0.0])
  rep[0, :, 1] = np.deg2rad([4.0, 0.0, 6.0])      # norms 5, 0, 6 → E = 11/3
  err = comp.reproduction_error(jnp.asarray(data), jnp.asarray(rep))
  np.testing.assert_allclose(err.series[0], [5.0, 0.0, 6.0], rtol=1e-5)
  np.testing.assert_allclose(err.E, [11.0 / 3.0, 0.0], rtol=1e-5)
  np.testing.assert_allclose(err.per_joint[0], [1.0, 10.0 / 3.0], rtol=1e-5)
  assert err.E.shape == (2,) and err.per_joint.shape == (2, 2) and err.series.shape == (2, 3)
