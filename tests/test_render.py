"""Offscreen rendering (mjx_musc.report.render): frames where an OpenGL backend exists, a clear
reason where none does (CI has none), and the keyframe resampling."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from mjx_musc.report import render

ROOT = pathlib.Path(__file__).resolve().parents[1]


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


def test_the_backend_is_chosen_without_the_user(monkeypatch):
  """MUJOCO_GL unset and no display: EGL, then OSMesa; the one that works is named; with
  none, each one tried and why. MUJOCO_GL set: only that one."""
  tried = []

  def probe(works):
    def _probe(name):
      tried.append(name)
      return None if name in works else f"{name} failed"
    return _probe

  monkeypatch.delenv("MUJOCO_GL", raising=False)
  monkeypatch.delenv("DISPLAY", raising=False)
  try:
    for works, want in ((("osmesa",), "osmesa"), (("egl", "osmesa"), "egl")):
      render.gl_backend.cache_clear()
      tried.clear()
      monkeypatch.setattr(render, "_probe", probe(works))
      assert render.gl_backend() == want
      assert tried == list(render.HEADLESS[:render.HEADLESS.index(want) + 1])
    render.gl_backend.cache_clear()
    monkeypatch.setattr(render, "_probe", probe(()))
    with pytest.raises(render.RenderUnavailable, match=r"tried egl: egl failed; osmesa: "
                       r"osmesa failed\); install libosmesa6"):
      render.gl_backend()
    render.gl_backend.cache_clear()
    tried.clear()
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(render, "_probe", probe(("osmesa",)))
    assert render.gl_backend() == "osmesa" and tried == ["osmesa"]
  finally:
    render.gl_backend.cache_clear()  # the real probe again for the other tests


def test_mp4_by_default_png_frames_on_request(tmp_path):
  frames = np.random.default_rng(0).integers(0, 255, (5, 32, 48, 3), dtype=np.uint8)
  if render.mp4_writer_problem() is not None:
    out = render.write_sequence(frames, tmp_path / "a", 24)
    assert out["mp4"] is None and out["png_frames"] and "video" in out["mp4_skipped"]
    assert len(list((tmp_path / "a").glob("frame_*.png"))) == 5
    return
  out = render.write_sequence(frames, tmp_path / "a", 24)
  assert out["mp4"] and not out["png_frames"] and (tmp_path / "a" / "video.mp4").is_file()
  assert not list((tmp_path / "a").glob("*.png")) and not list((tmp_path / "a").glob(".*"))
  out = render.write_sequence(frames, tmp_path / "b", 24, png_frames=True)
  assert out["png_frames"] and len(list((tmp_path / "b").glob("frame_*.png"))) == 5
  import imageio.v2 as imageio

  back = np.stack(imageio.mimread(tmp_path / "a" / "video.mp4"))
  assert back.shape == frames.shape


@pytest.mark.parametrize("override, key", [
    ("experiment.video.methods=[ALL,W-X]", r"experiment\.video\.methods: \['W-X'\] are not "),
    ("experiment.video.methods=[ALL-O]", r"experiment\.video\.methods: \['ALL-O'\]"),
    ("experiment.video.teaching=16", r"experiment\.video\.teaching must be in \[0, "),
    ("experiment.video.fps=0", r"experiment\.video\.fps"),
])
def test_bad_video_keys_are_named_before_any_rollout(override, key):
  from mjx_musc.errors import ConfigError
  from mjx_musc.runners.registry import load_config

  with pytest.raises(ConfigError, match=key):
    load_config([override])
  with pytest.raises(ConfigError, match=r"experiment\.video\.limiter"):
    load_config(["experiment.limiter=[false]", "experiment.video.limiter=true"])


def test_the_comparison_video_shows_all_theta_none_by_default():
  v = render.ComparisonVideoConfig()
  assert render.video_methods(v, ["ALL", "W-H", "NONE", "THETA"]) == ["ALL", "THETA", "NONE"]
  assert render.video_methods(v, ["ALL-O", "NONE"]) == ["NONE"]
  assert render.video_methods(v, ["W-H", "W-S"]) == ["W-H", "W-S"]
  v.methods = ["W-H"]
  assert render.video_methods(v, ["ALL", "W-H"]) == ["W-H"]
  assert v.fps >= 24


def test_a_failing_mp4_writer_leaves_png_frames(tmp_path, monkeypatch):
  """ffmpeg is a subprocess: a large process can fail to fork it (ENOMEM, seen after five
  comparison runs in one process); the frames then go out as PNGs, nothing half-written."""
  if render.mp4_writer_problem() is not None:
    pytest.skip("no MP4 writer installed")
  import imageio.v2 as imageio

  def fail(*args, **kwargs):
    raise OSError(12, "Cannot allocate memory")

  monkeypatch.setattr(imageio, "mimwrite", fail)
  frames = np.zeros((3, 16, 16, 3), np.uint8)
  out = render.write_sequence(frames, tmp_path / "v", 24)
  assert out["mp4"] is None and out["png_frames"]
  assert "Cannot allocate memory" in out["mp4_skipped"]
  assert sorted(p.name for p in (tmp_path / "v").iterdir()) == [
      "frame_00000.png", "frame_00001.png", "frame_00002.png"]


def _projected(body, qpos, lookat, distance, azimuth, elevation, width, height):
  """Every framed point in the free camera's normalised image coordinates (±1: the edges)."""
  forward, up, right = render.camera_axes(azimuth, elevation)
  v = render.moving_points(body, qpos) - (lookat - distance * forward)
  z = v @ forward
  tan_v = np.tan(np.deg2rad(body.mj_model.vis.global_.fovy) / 2)
  return (v @ right) / (z * tan_v * width / height), (v @ up) / (z * tan_v)


@pytest.mark.parametrize("which", ["default arm", "planar BYO arm"])
def test_the_free_camera_frames_the_body(which, body):
  """Issue 35 item 6: the arm fills most of its panel whatever the MJCF's size (the default
  arm; the planar BYO arm, another size and layout) and stays inside it over the motion."""
  import mjx_musc as mm

  if which != "default arm":
    body = mm.load_body(mm.BodyConfig(mjcf=str(ROOT / "tests" / "assets" / "planar_arm.xml"),
                                      force_site="fingertip",
                                      record_sites=["wrist", "fingertip"]))
  m = body.mj_model
  rng = np.random.default_rng(0)
  lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
  qpos = np.repeat(m.qpos0[None], 12, axis=0)
  qpos[:, :m.njnt] = lo + (hi - lo) * rng.uniform(0.2, 0.8, (12, m.njnt))  # hinges only
  for width, height, az, el in [(240, 180, 120.0, -15.0), (480, 360, 60.0, -20.0),
                                (160, 320, 90.0, 0.0)]:
    lookat, distance = render.frame_camera(body, qpos, width=width, height=height,
                                           azimuth=az, elevation=el)
    x, y = _projected(body, qpos, lookat, distance, az, el, width, height)
    span = max(np.abs(x).max(), np.abs(y).max())
    assert span <= 1.0, (which, width, height, span)  # inside the panel
    assert span >= 0.6, (which, width, height, span)  # and most of it
  # The framing is the default (experiment.video.distance: null; a number overrides it).
  assert render.ComparisonVideoConfig().distance is None
