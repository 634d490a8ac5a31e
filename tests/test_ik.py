"""Damped-least-squares IK (mjx_musc.protocol.ik) against C MuJoCo's kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjx_musc.model import scenarios
from mjx_musc.protocol import ik
from mjx_musc.errors import ConfigError


def _c_site(body, theta, site):
  d = mujoco.MjData(body.mj_model)
  d.qpos[:] = np.asarray(scenarios.full_qpos(body, theta))
  mujoco.mj_kinematics(body.mj_model, d)
  return d.site(site).xpos.copy()


def test_reaches_a_path_inside_the_posture_range(body):
  # Targets: where known postures put the hand (reachable by construction). Two of them,
  # the first from the rest posture and the next from the first: the shape of the
  # unreachable-target test and test_static_state's, one compiled program for all three.
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  postures = lo + np.array([[0.3, 0.4, 0.5, 0.6, 0.5], [0.4, 0.5, 0.5, 0.5, 0.5]]) * (hi - lo)
  targets = np.stack([_c_site(body, p, "hand") for p in postures])[:, None]
  res = ik.solve_ik(body, targets, sites=["hand"], iterations=80)
  theta = np.asarray(res.theta)
  assert np.all(np.asarray(res.error) < 1e-3), res.error  # m
  assert np.all(theta >= lo - 1e-6) and np.all(theta <= hi + 1e-6)
  # MJX's site positions equal C MuJoCo's at the solution (float32 kinematics: 1e-5 m).
  for k in range(len(theta)):
    np.testing.assert_allclose(np.asarray(res.position)[k, 0], _c_site(body, theta[k], "hand"),
                               atol=1e-5)
  ik.check_reachable(res, [1e-3], field="path", sites=["hand"])  # no error


def test_unreachable_target_is_reported_not_clipped(body):
  targets = np.array([[[0.3, 0.0, 1.0]], [[2.0, 0.0, 1.3]]])  # the second is 2 m away
  res = ik.solve_ik(body, targets, sites=["hand"], iterations=40)
  assert float(np.asarray(res.error)[1, 0]) > 1.0
  with pytest.raises(ConfigError, match=r"experiment.path.waypoints: 1 of 2 targets are out of "
                     r"reach; worst: site 'hand' misses by \d+\.\d mm .* at t = 0.40 s"):
    ik.check_reachable(res, [2e-3], field="experiment.path.waypoints", sites=["hand"],
                       times=np.array([0.2, 0.4]))


def test_two_sites_and_bad_names(body):
  with pytest.raises(ConfigError, match=r"ik.sites: unknown site 'nib'"):
    ik.solve_ik(body, np.zeros((1, 1, 3)), sites=["nib"])
  with pytest.raises(ConfigError, match=r"expected \(K, 2, 3\)"):
    ik.solve_ik(body, np.zeros((1, 1, 3)), sites=["pen_tip", "hand"])
