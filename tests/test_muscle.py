"""Muscle unit: slack, monotone convex tension, closed form, motor servo limits."""

import jax.numpy as jnp
import numpy as np
import pytest

import mjx_musc as mm


@pytest.fixture(scope="module")
def unit(body):
  return mm.sim_params(body, realism=mm.RealismConfig(enabled=False)).muscle


def test_zero_tension_when_slack(unit):
  e = jnp.array([-0.01, -1e-4, 0.0])[:, None] * jnp.ones((1, 15))
  np.testing.assert_array_equal(np.asarray(mm.elastic_tension(e, unit)), 0.0)
  np.testing.assert_array_equal(np.asarray(mm.muscle_tension(e, jnp.ones_like(e), unit)), 0.0)


def test_tension_strictly_increasing_and_convex(unit):
  e = jnp.linspace(0.0, 0.012, 241)[:, None] * jnp.ones((1, 15))
  f = np.asarray(mm.elastic_tension(e, unit), dtype=np.float64)
  df = np.diff(f, axis=0)
  assert (df > 0).all()
  assert (np.diff(df, axis=0) > -1e-3).all()  # float32 rounding of a convex curve
  # Convexity in float64 through the closed form's derivative: slope rises.
  assert (df[-1] > df[0] * 2).all()


def test_tension_equals_series_formula(unit):
  """f solves f = k1·u + k2·u² with u = e − f/k_d (grommet in series with Dyneema)."""
  k1, k2, kd = 1.5e4, 2.0e7, 2.0e5  # the packaged defaults (BodyConfig().unit)
  for e in [0.5e-3, 1e-3, 2.4e-3, 3e-3, 5e-3]:
    f = float(mm.elastic_tension(jnp.full((15,), e), unit)[0])
    u = e - f / kd
    assert abs(k1 * u + k2 * u * u - f) < 1e-3 * f
  # Hand-computed at e = 3 mm: A = k2/kd² = 5e-4, B = 1 + k1/kd + 2 k2 e/kd = 1.675,
  # C = k1 e + k2 e² = 225; f = 2C / (B + sqrt(B² − 4AC)) = 450 / 3.20980 = 140.195 N.
  f3 = float(mm.elastic_tension(jnp.full((15,), 3e-3), unit)[0])
  assert f3 == pytest.approx(140.195, abs=0.01)


def test_inverse_round_trip(unit):
  f = jnp.linspace(0.0, 500.0, 11)[:, None] * jnp.ones((1, 15))
  e = mm.elongation_at_tension(f, unit)
  np.testing.assert_allclose(np.asarray(mm.elastic_tension(e, unit)), np.asarray(f), atol=0.02)


def test_degradation_softens(unit):
  soft = unit.replace(stiffness_scale=unit.stiffness_scale * 0.8)
  e = jnp.full((15,), 3e-3)
  assert (np.asarray(mm.elastic_tension(e, soft)) < np.asarray(mm.elastic_tension(e, unit))).all()


def test_motor_speed_and_tension_limits(unit):
  dt = 0.002
  l = jnp.zeros(15)
  far = jnp.full((15,), -1.0)  # a target 1 m away: the speed limit binds
  step = mm.motor_step(l, far, jnp.full((15,), -10.0), unit, dt)
  np.testing.assert_allclose(np.asarray(step), -0.2 * dt, rtol=1e-6)
  # Current limit: the motor cannot wind the elongation past g⁻¹(f_limit).
  length = jnp.zeros(15)
  e_max = mm.elongation_at_tension(unit.motor_tension_limit, unit)
  l_new = mm.motor_step(-e_max + 1e-4, -e_max - 1e-3, length, unit, dt)
  np.testing.assert_allclose(np.asarray(l_new), -np.asarray(e_max), rtol=1e-5)
