"""Stiffness control, tension limiter and keyframe interpolation against hand-computed values."""

import jax.numpy as jnp
import numpy as np
import pytest

import mjx_musc as mm

MM = 1e-3


def _lim(f_max=100.0, enabled=True):
  return mm.paper_limiter_params(1, f_max=f_max, enabled=enabled)


def _run(fs, p, dle=0.0):
  out = []
  d = jnp.array([dle])
  for f in fs:
    d = mm.tension_limiter(d, jnp.array([f]), p)
    out.append(float(d[0]))
  return np.array(out)


def test_paper_constants_in_si():
  p = _lim()
  assert float(p.c_minus[0]) == pytest.approx(0.001 * MM)
  assert float(p.c_plus[0]) == pytest.approx(0.003 * MM)
  assert float(p.c_gain[0]) == pytest.approx(2.0 * MM)


def test_stiffness_compensation_hand_computed():
  p = mm.StiffnessControlParams(stiffness=jnp.array([5e4, 5e4, 2e4]),
                                f_bias=jnp.array([10.0, 10.0, 0.0]))
  f = jnp.array([10.0, 60.0, 100.0])
  # l_comp = −(f − f_bias)/K: 0, −(50/5e4) = −1 mm, −(100/2e4) = −5 mm.
  np.testing.assert_allclose(np.asarray(mm.stiffness_compensation(f, p)),
                             [0.0, -1.0 * MM, -5.0 * MM], atol=1e-9)
  # Motor target = l_cmd + Δl_e − l_comp(f): at f = f_ref it is l_cmd − l_comp(f_ref).
  tgt = mm.motor_target(jnp.full(3, 0.2), jnp.array([0.0, 0.5 * MM, 0.0]), f, p)
  np.testing.assert_allclose(np.asarray(tgt), [0.2, 0.2 + 1.5 * MM, 0.2 + 5 * MM], atol=1e-7)


def test_limiter_below_threshold_stays_zero():
  np.testing.assert_array_equal(_run([0.0, 50.0, 99.9, 100.0], _lim()), 0.0)


def test_limiter_ramp_hand_computed():
  """Tension ramp 100 → 120 N in 5 N steps, then back below f_max."""
  fs = [105.0, 110.0, 115.0, 120.0, 120.0, 90.0, 50.0, 50.0, 50.0]
  got = _run(fs, _lim())
  # Above f_max: Δ += min(C_gain d − Δ, C_plus d) with C_plus d = 0.003·d mm (d = 5..20 N)
  # and C_gain d = 2·d mm never binding here: 0.015, +0.030, +0.045, +0.060, +0.060 mm.
  up = np.cumsum([0.015, 0.030, 0.045, 0.060, 0.060])
  # Below: Δ += max(−Δ, −C_minus d): d = 10 → −0.010 mm, then d = 50 → −0.050 mm thrice.
  down = up[-1] - np.cumsum([0.010, 0.050, 0.050, 0.050])
  np.testing.assert_allclose(got, np.concatenate([up, down]) * MM, atol=1e-9)


def test_limiter_saturates_at_gain_times_excess():
  """A constant 0.5 N excess: steps of C_plus·d = 1.5 µm up to C_gain·d = 1 mm."""
  got = _run([100.5] * 700, _lim())
  assert got[0] == pytest.approx(0.0015 * MM, rel=1e-4)
  assert got[665] == pytest.approx(666 * 0.0015 * MM, rel=1e-3)  # still ramping
  np.testing.assert_allclose(got[667:], 1.0 * MM, rtol=1e-5)  # saturated at C_gain·d
  # Then a larger excess raises the ceiling; a smaller one pulls Δl_e down to C_gain·d.
  lower = _run([100.25] * 3, _lim(), dle=got[-1])
  np.testing.assert_allclose(lower, 0.5 * MM, rtol=1e-5)


def test_limiter_decays_back_to_zero_and_not_below():
  """From 1 mm at f = 50 N (d = 50): −0.05 mm a step, 0 after 20 steps, then stays 0."""
  got = _run([50.0] * 25, _lim(), dle=1.0 * MM)
  np.testing.assert_allclose(got[:20], (1.0 - 0.05 * np.arange(1, 21)) * MM, atol=1e-8)
  np.testing.assert_allclose(got[20:], 0.0, atol=1e-9)
  assert (got >= -1e-12).all()


def test_limiter_disabled_is_zero():
  np.testing.assert_array_equal(_run([150.0] * 5, _lim(enabled=False)), 0.0)


def test_interpolate_keyframes():
  kf = jnp.array([[0.0], [1.0], [3.0]])
  ticks = jnp.arange(3 * 4)
  got = np.array([float(mm.interpolate_keyframes(kf, t, 4)[0]) for t in ticks])
  # Interval 0 holds keyframe 0; interval k moves linearly from k−1 to k over 4 ticks.
  np.testing.assert_allclose(got, [0, 0, 0, 0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0])
