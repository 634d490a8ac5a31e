"""Offscreen rendering (mjx_musc.report.render): frames where an OpenGL backend exists, a clear
reason where none does (CI has none), and the keyframe resampling."""

from __future__ import annotations

import numpy as np
import pytest

from mjx_musc.report import render


def test_resample_interpolates_from_rest_at_the_first_keyframe():
  theta = np.array([[0.0, 1.0], [1.0, 1.0], [3.0, 0.0]])  # keyframes at 0.2, 0.4, 0.6 s
  out = render.resample(theta, 0.2, 10)  # frames at 0, 0.1, ..., 0.6 s
  np.testing.assert_allclose(out[:, 0], [0.0, 0.0, 0.0, 0.5, 1.0, 2.0, 3.0])
  np.testing.assert_allclose(out[:, 1], [1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.0])


def test_frames_or_a_reason(body):
  problem = render.backend_problem()
  if problem is not None:
    assert "MUJOCO_GL" in problem  # tells the user what to set
    with pytest.raises(render.RenderUnavailable, match="MUJOCO_GL"):
      render.make_renderer(body, 32, 24)
    return
  qpos = np.repeat(body.mj_model.qpos0[None], 2, axis=0)
  qpos[1, 0] = 0.5
  frames = render.render_frames(body, qpos, width=32, height=24)
  assert frames.shape == (2, 24, 32, 3) and frames.dtype == np.uint8
  assert frames.std() > 0 and not np.array_equal(frames[0], frames[1])
