"""Rendered videos of rollouts with MuJoCo's offscreen renderer.

The OpenGL backend (:func:`gl_backend`): ``MUJOCO_GL`` when set; else, with a display,
MuJoCo's default (``glfw``); else the first that works of ``egl`` (a GPU driver, headless)
and ``osmesa`` (CPU software rendering, Debian/Ubuntu package ``libosmesa6``), each probed
once in a subprocess; runs say which one drew. Where none works, :func:`task_video` and
:func:`teaching_video` skip the video and say why; everything else in a run is kept.

Frames are drawn from the recorded keyframe joint angles (every 0.2 s), linearly
interpolated to the frame rate; panels side by side (original | teaching | methods);
``video.mp4`` through ``imageio-ffmpeg`` (the ``video`` extra), PNG frames on request or
where it is missing. The task experiments' ``experiment.video`` group
(:class:`VideoConfig`) and the comparison's (:class:`ComparisonVideoConfig`), with
:func:`check_video`, are here.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import importlib
import os
import pathlib
import subprocess
import sys
import warnings
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from mjx_musc.frames import yaw_quat
from mjx_musc.protocol.tasks import TaskResult, TaskSetup, Variations
from mjx_musc.protocol.teaching import TeachingResult
from mjx_musc.errors import ConfigError
from mjx_musc.schema import check_positive
from mjx_musc.sim.body import Body, mocap_poses


@dataclasses.dataclass
class VideoSettings:
  """What every rendered video shares (``experiment.video`` of a task or a comparison).

  Attributes:
    enabled: render (skipped with a message where no OpenGL backend is available).
    methods: the reproductions rendered beside the original and the teaching.
    width: pixels per panel.
    height: pixels.
    camera: a camera of the MJCF (``null``: a free camera from ``azimuth``/``elevation``
      that frames the moving body and the object's centre, if any, over the whole video:
      :func:`frame_camera`).
    azimuth: the free camera's azimuth, deg (90: looking along +y from the arm's side).
    elevation: deg (negative: from above).
    distance: m; ``null``: the distance at which the body's bounding box over the video
      fills :data:`FRAME_FILL` of the panel (any MJCF's size).
    fps: frames per second (frames between keyframes interpolated).
    png_frames: also write every frame as a PNG (always, where no MP4 writer exists).
  """

  enabled: bool = True
  methods: list[str] = dataclasses.field(default_factory=lambda: ["ALL"])
  width: int = 480
  height: int = 360
  camera: str | None = None
  azimuth: float = 60.0
  elevation: float = -20.0
  distance: float | None = None
  fps: int = 24
  png_frames: bool = False


@dataclasses.dataclass
class VideoConfig(VideoSettings):
  """A task run's video (:func:`task_video`).

  Attributes:
    variation: which variation.
  """

  variation: int = 0


@dataclasses.dataclass
class ComparisonVideoConfig(VideoSettings):
  """A comparison run's video of one teaching (:func:`teaching_video`): original |
  teaching (the human's force as an arrow at the hand) | each method, with a caption.

  Attributes:
    methods: the reproductions shown (methods of the run; ``null``: those of ALL, THETA,
      NONE the run has, else its first three).
    teaching: which teaching (``null``: ``experiment.plot_teaching``).
    limiter: which limiter setting's teaching (``null``: the run's last, as the teaching
      figure).
    force_scale_m_per_n: the force arrow's length per newton, m.
  """

  methods: list[str] | None = None
  width: int = 240
  height: int = 180
  azimuth: float = 120.0
  elevation: float = -15.0
  teaching: int | None = None
  limiter: bool | None = None
  force_scale_m_per_n: float = 0.01


def check_video(v: VideoSettings, where: str) -> None:
  """Range checks of the video's size and rate (which variation, teaching and methods
  exist is the experiment's check)."""
  check_positive(f"{where}.width", v.width)
  check_positive(f"{where}.height", v.height)
  check_positive(f"{where}.fps", v.fps)
  if v.distance is not None:
    check_positive(f"{where}.distance", v.distance)
  if v.methods is not None and not v.methods:
    raise ConfigError(f"{where}.methods: list at least one method (or null)")


def video_methods(v: ComparisonVideoConfig, names: Sequence[str]) -> list[str]:
  """The methods a comparison's video shows: ``v.methods``, or by default those of ALL,
  THETA and NONE that the run has (else its first three)."""
  if v.methods is not None:
    return list(v.methods)
  return [m for m in ("ALL", "THETA", "NONE") if m in names] or list(names[:3])


class RenderUnavailable(RuntimeError):
  """No OpenGL context could be made (the message says which backends were tried)."""


_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=".1"/></worldbody></mujoco>')
r = mujoco.Renderer(m, height=8, width=8)
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r.update_scene(d)
r.render()
r.close()
"""
#: Headless backends tried in this order where ``MUJOCO_GL`` is unset and there is no
#: display: EGL (a GPU driver), then OSMesa (CPU software rendering, ``libosmesa6``).
HEADLESS = ("egl", "osmesa")


@contextlib.contextmanager
def _exec_right_after_fork():
  """Silence Python's warning that forking a multithreaded (JAX) process may deadlock:
  ``subprocess`` execs right after the fork, touching no lock (the probe, ffmpeg)."""
  with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
    yield


def _probe(name: str | None) -> str | None:
  """Why backend ``name`` (``None``: MuJoCo's default) cannot draw here; ``None`` if it can.

  In a subprocess: a failing backend (GLFW without a display) can abort the process.
  """
  env = os.environ.copy()
  if name is not None:
    env["MUJOCO_GL"] = name
    env.pop("PYOPENGL_PLATFORM", None)
  try:
    with _exec_right_after_fork():
      p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         timeout=120, env=env)
  except (OSError, subprocess.TimeoutExpired) as e:
    return f"probe did not run ({type(e).__name__}: {e})"
  if p.returncode == 0:
    return None
  last = [line for line in (p.stderr or p.stdout).strip().splitlines() if line.strip()]
  return last[-1] if last else f"exit status {p.returncode}"


@functools.cache
def gl_backend() -> str:
  """The OpenGL backend that draws here: ``MUJOCO_GL`` when set; else with a display
  MuJoCo's default (``glfw``); else the first of :data:`HEADLESS` that works. Probed once
  per process.

  Raises:
    RenderUnavailable: naming each backend tried and why it failed.
  """
  chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
  if chosen:
    why = _probe(chosen)
    if why is None:
      return chosen
    raise RenderUnavailable(f"no OpenGL context with MUJOCO_GL={chosen!r} ({why}); "
                            "MUJOCO_GL=egl needs a GPU driver, osmesa libosmesa6")
  tried = []
  for name in (("glfw",) if os.environ.get("DISPLAY") else ()) + HEADLESS:
    why = _probe(name)
    if why is None:
      return name
    tried.append(f"{name}: {why}")
  raise RenderUnavailable("no OpenGL context (MUJOCO_GL unset; tried " + "; ".join(tried)
                          + "); install libosmesa6 (Debian/Ubuntu) for CPU rendering or set "
                          "MUJOCO_GL")


def backend_problem() -> str | None:
  """Why nothing can be drawn here (``None``: :func:`gl_backend` found a backend)."""
  try:
    gl_backend()
  except RenderUnavailable as e:
    return str(e)
  return None


def _use(name: str) -> None:
  """Make MuJoCo's renderer create ``name`` contexts in this process (it picked its
  context class from ``MUJOCO_GL`` when imported)."""
  from mujoco.rendering.classic import gl_context

  if name in ("egl", "osmesa"):
    module = importlib.import_module(f"mujoco.{name}")  # sets PYOPENGL_PLATFORM if unset
    gl_context.GLContext = module.GLContext


#: Tessellation of the drawn capsules and cylinders (``vis.quality.numslices`` /
#: ``numstacks``; MuJoCo's default 28 × 16). The 15 tendons are most of a frame: with
#: software rendering 8 × 4 draws a 240 × 180 panel in 4.6 ms against 38 ms, a picture
#: that differs from the default's by 0.27 of 255 per pixel on average (a one-off
#: measurement, 2026-12-18, 2 cores, Mesa EGL; no benchmark in the repo repeats it).
TESSELLATION = (8, 4)


def make_renderer(body: Body, width: int, height: int) -> mujoco.Renderer:
  """An offscreen renderer on :func:`gl_backend` (coarser :data:`TESSELLATION` than the
  model's, where its own is finer), or :class:`RenderUnavailable`."""
  name = gl_backend()
  m = copy.deepcopy(body.mj_model)  # the context is made from the model's vis.quality
  m.vis.quality.numslices = min(int(m.vis.quality.numslices), TESSELLATION[0])
  m.vis.quality.numstacks = min(int(m.vis.quality.numstacks), TESSELLATION[1])
  try:
    _use(name)
    return mujoco.Renderer(m, height=height, width=width)
  except Exception as e:  # noqa: BLE001 - every backend fails differently
    raise RenderUnavailable(f"no OpenGL context with {name} in this process "
                            f"({type(e).__name__}: {e})") from None


def render_frames(body: Body, qpos: np.ndarray, *, mocap_pos: np.ndarray | None = None,
                  mocap_quat: np.ndarray | None = None, width: int = 480, height: int = 360,
                  camera: str | None = None, lookat: Sequence[float] | None = None,
                  azimuth: float = 60.0, elevation: float = -20.0, distance: float = 1.5,
                  renderer: mujoco.Renderer | None = None, force: np.ndarray | None = None,
                  force_site: int | None = None, force_scale: float = 0.01) -> np.ndarray:
  """``(F, height, width, 3)`` uint8 images of the body at ``qpos`` ``(F, nq)``.

  Args:
    mocap_pos, mocap_quat: ``(n_mocap, 3/4)`` where the scene's objects are.
    camera: a named camera of the model; ``None``: a free camera at ``lookat``.
    lookat: the free camera's target (default: the model's centre).
    azimuth, elevation, distance: the free camera's view (deg, deg, m).
    force: ``(F, 3)`` an external force (world frame, N) drawn as an arrow ending at the
      site ``force_site``, ``force_scale`` m per N (none below 0.5 N).
  """
  m = body.mj_model
  d = mujoco.MjData(m)
  own = renderer is None
  r = make_renderer(body, width, height) if own else renderer
  cam: Any = camera
  if camera is None:
    cam = mujoco.MjvCamera()
    cam.lookat[:] = np.asarray(lookat if lookat is not None else m.stat.center)
    cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
  frames = np.empty((len(qpos), height, width, 3), np.uint8)
  try:
    for k, q in enumerate(qpos):
      d.qpos[:] = q
      if mocap_pos is not None:
        d.mocap_pos[:] = mocap_pos
      if mocap_quat is not None:
        d.mocap_quat[:] = mocap_quat
      mujoco.mj_forward(m, d)
      r.update_scene(d, camera=cam)
      # No shadows or reflections: with software rendering (OSMesa, Mesa's EGL) they cost
      # 3.5× the frame (150 against 44 ms at 240 × 180, 2 cores, 2026-12-18).
      r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
      r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
      if force is not None and np.linalg.norm(force[k]) > 0.5 and r.scene.ngeom < r.scene.maxgeom:
        tip = d.site_xpos[force_site].copy()
        g = r.scene.geoms[r.scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                            np.zeros(9), np.array([0.9, 0.1, 0.1, 1.0], np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.012,
                             tip - force_scale * np.asarray(force[k], np.float64), tip)
        r.scene.ngeom += 1
      frames[k] = r.render()
  finally:
    if own:
      r.close()
  return frames


def resample(theta: np.ndarray, period: float, fps: int) -> np.ndarray:
  """Keyframe values ``(T, D)`` (at ``(k + 1) · period``, from rest at ``theta[0]`` at
  ``t = 0``) linearly interpolated to ``fps`` frames per second."""
  t_key = period * np.arange(len(theta) + 1)
  x = np.concatenate([theta[:1], theta])
  t = np.arange(0.0, t_key[-1] + 1e-9, 1.0 / fps)
  return np.stack([np.interp(t, t_key, x[:, j]) for j in range(x.shape[1])], -1)


def mp4_writer_problem() -> str | None:
  """Why no MP4 can be written here (``None``: ``imageio`` with ``imageio-ffmpeg`` is
  installed, the ``video`` extra)."""
  try:
    import imageio.v2  # noqa: F401
    import imageio_ffmpeg

    imageio_ffmpeg.get_ffmpeg_exe()
  except Exception as e:  # noqa: BLE001 - either package missing, or no ffmpeg binary
    return f"no MP4 writer ({type(e).__name__}: {e}); pip install -e '.[video]'"
  return None


def write_sequence(frames: np.ndarray, directory: pathlib.Path, fps: int, *,
                   png_frames: bool = False) -> dict[str, Any]:
  """``video.mp4`` in ``directory`` (H.264 through ``imageio-ffmpeg``), and PNG frames
  ``frame_00000.png …`` when asked (``png_frames``) or where no MP4 writer is installed.

  The MP4 is written under a temporary name and renamed: a reader never sees half of it.
  """
  directory.mkdir(parents=True, exist_ok=True)
  out: dict[str, Any] = {"frames": len(frames), "directory": str(directory), "mp4": None,
                         "png_frames": False, "fps": int(fps)}
  problem = mp4_writer_problem()
  if problem is None:
    import imageio.v2 as imageio

    tmp = directory / ".video.mp4.tmp.mp4"
    try:
      with _exec_right_after_fork():
        imageio.mimwrite(tmp, list(frames), fps=fps, macro_block_size=8)
      os.replace(tmp, directory / "video.mp4")
      out["mp4"] = str(directory / "video.mp4")
    except (OSError, RuntimeError) as e:
      # ffmpeg is a subprocess: a large process can fail to fork it (ENOMEM, seen after
      # five comparison runs in one process). The frames then go out as PNGs; the run
      # keeps everything else.
      with contextlib.suppress(OSError):
        tmp.unlink()
      problem = f"the MP4 writer failed ({type(e).__name__}: {e})"
  if problem is not None:
    out["mp4_skipped"] = problem
  if png_frames or problem is not None:
    import matplotlib.image

    for k, f in enumerate(frames):
      matplotlib.image.imsave(directory / f"frame_{k:05d}.png", f)
    out["png_frames"] = True
  return out


def task_video(directory: pathlib.Path, vid: VideoConfig, setup: TaskSetup, var: Variations,
               res: TaskResult) -> dict[str, Any]:
  """Original | teaching | ``vid.methods`` side by side for variation ``vid.variation``.

  Returns:
    What was written (``rendered``: bool, ``message``, ``panels``, frame count, paths);
    ``rendered=False`` with the reason when disabled or no OpenGL backend exists.
  """
  if not vid.enabled:
    return {"rendered": False, "message": "skipped: experiment.video.enabled=false"}
  from mjx_musc.model.scenarios import full_qpos

  i = vid.variation
  panels = ["original", "teaching"] + list(vid.methods)
  body = setup.body
  mocap_pos, mocap_quat = mocap_poses(body)
  mocap_pos[setup.mocap] = var.object_pos[i]
  mocap_quat[setup.mocap] = yaw_quat(var.object_yaw[i])
  qpos = {name: np.stack([np.asarray(full_qpos(body, th)) for th in resample(
      res.theta[i, res.names.index(name)], setup.spec.keyframe_period, vid.fps)])
      for name in panels}
  lookat, distance = frame_camera(body, np.concatenate(list(qpos.values())), width=vid.width,
                                  height=vid.height, azimuth=vid.azimuth,
                                  elevation=vid.elevation, extra_points=var.object_pos[i])
  distance = distance if vid.distance is None else vid.distance
  try:
    renderer = make_renderer(body, vid.width, vid.height)
  except RenderUnavailable as e:
    return {"rendered": False, "message": f"video skipped: {e}"}
  try:
    strips = []
    for name in panels:
      strips.append(render_frames(body, qpos[name], mocap_pos=mocap_pos, mocap_quat=mocap_quat,
                                  width=vid.width, height=vid.height, camera=vid.camera,
                                  lookat=lookat, azimuth=vid.azimuth, elevation=vid.elevation,
                                  distance=distance, renderer=renderer))
  finally:
    renderer.close()
  frames = np.concatenate(strips, axis=2)  # panels side by side
  out = write_sequence(frames, pathlib.Path(directory), vid.fps, png_frames=vid.png_frames)
  backend = gl_backend()
  return {"rendered": True, "panels": panels, "variation": i, "gl_backend": backend,
          "message": f"{out['frames']} frames ({' | '.join(panels)}) drawn with {backend} in "
                     f"{directory}" + ("" if out["mp4"] else
                                       f" (PNG only: {out.get('mp4_skipped')})"), **out}


#: The share of the panel's limiting side that the framed bounding box spans.
FRAME_FILL = 0.85


def camera_axes(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """``(forward, up, right)`` unit vectors of MuJoCo's free camera (``mjv_updateCamera``:
  forward = (cos e cos a, cos e sin a, sin e), up = (−sin e cos a, −sin e sin a, cos e))."""
  a, e = np.deg2rad(azimuth), np.deg2rad(elevation)
  forward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
  up = np.array([-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)])
  return forward, up, np.cross(forward, up)


def moving_points(body: Body, qpos: np.ndarray) -> np.ndarray:
  """``(P, 3)`` world points that bound the moving part of the body over ``qpos``
  ``(F, nq)``: each geom of a body with a joint (or below one), its centre ± its bounding
  radius along the world axes, at every frame. The static stand is left out."""
  m = body.mj_model
  d = mujoco.MjData(m)
  moves = np.zeros(m.nbody, bool)
  for b in range(1, m.nbody):  # parents come before children in MuJoCo's body order
    moves[b] = m.body_jntnum[b] > 0 or moves[m.body_parentid[b]]
  geoms = [g for g in range(m.ngeom) if moves[m.geom_bodyid[g]]]
  offsets = np.concatenate([np.zeros((1, 3)), np.eye(3), -np.eye(3)])  # centre and ±axes
  pts = []
  for q in np.atleast_2d(qpos):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    if geoms:
      c = d.geom_xpos[geoms]  # (G, 3)
      r = m.geom_rbound[geoms][:, None, None]  # (G, 1, 1)
      pts.append((c[:, None, :] + r * offsets[None]).reshape(-1, 3))
    else:  # no geoms on the moving bodies: their origins (all bodies where none moves)
      pts.append(d.xpos[np.nonzero(moves)[0]] if moves.any() else d.xpos)
  return np.concatenate(pts)


def frame_camera(body: Body, qpos: np.ndarray, *, width: int, height: int, azimuth: float,
                 elevation: float, extra_points: np.ndarray | None = None,
                 fill: float = FRAME_FILL) -> tuple[np.ndarray, float]:
  """``(lookat (3,), distance)`` of a free camera from ``azimuth``/``elevation`` whose
  view holds the moving body over all frames ``qpos`` ``(F, nq)`` (and ``extra_points``
  ``(P, 3)``, e.g. an object), the box of those points filling ``fill`` of the panel on
  its limiting side.

  The points' extents along the camera's right and up axes, ``w`` and ``h``, must fit
  ``fill · 2 (D − δ) tan(φ/2)`` with the vertical field of view ``φ`` of the model
  (``vis.global.fovy``), the horizontal one from the aspect ``width / height``, and the
  box's half-depth ``δ`` toward the camera; ``D`` is the smallest distance that does.
  """
  qpos = np.atleast_2d(qpos)
  finite = np.isfinite(qpos).all(axis=-1)  # a diverged reproduction must not move the view
  pts = moving_points(body, qpos[finite] if finite.any() else body.mj_model.qpos0[None])
  if extra_points is not None:
    pts = np.concatenate([pts, np.asarray(extra_points, np.float64).reshape(-1, 3)])
  pts = pts[np.isfinite(pts).all(axis=-1)]
  forward, up, right = camera_axes(azimuth, elevation)
  lo, hi = pts.min(axis=0), pts.max(axis=0)
  lookat = 0.5 * (lo + hi)
  rel = pts - lookat
  half_w = float(np.abs(rel @ right).max())
  half_h = float(np.abs(rel @ up).max())
  depth = float(np.abs(rel @ forward).max())
  tan_v = np.tan(np.deg2rad(body.mj_model.vis.global_.fovy) / 2)
  tan_h = tan_v * width / height
  distance = depth + max(half_w / tan_h, half_h / tan_v) / fill
  return lookat, float(max(distance, 1e-3))


def caption_strip(width: int, texts: Sequence[str], panel_width: int, height: int = 34
                  ) -> np.ndarray:
  """``(height, width, 3)`` uint8: ``texts[i]`` (one or two lines) written over panel
  ``i``, dark on white."""
  from PIL import Image, ImageDraw

  img = Image.new("RGB", (width, height), "white")
  draw = ImageDraw.Draw(img)
  for i, text in enumerate(texts):
    draw.multiline_text((i * panel_width + 4, 2), text, fill=(20, 20, 20), spacing=2)
  return np.asarray(img)


def teaching_video(directory: pathlib.Path, vid: ComparisonVideoConfig, body: Body,
                   result: TeachingResult, names: Sequence[str], *, limiter_index: int,
                   teaching: int, keyframe_period: float) -> dict[str, Any]:
  """One teaching of a comparison run as a video: original | teaching (the human's force
  as a red arrow at the hand) | the methods (:func:`video_methods`), side by side, at ``vid.fps`` from the
  keyframe angles; a caption per panel with the time and ``‖θ_data − θ‖`` (degrees) of
  that panel's motion at that instant (the teaching's panel: the force's magnitude).

  Returns:
    What was written (``rendered``, ``message``, ``gl_backend``, ``panels``, the file
    paths); ``rendered=False`` with the reason where disabled or no OpenGL backend exists.
  """
  if not vid.enabled:
    return {"rendered": False, "message": "skipped: experiment.video.enabled=false"}
  from mjx_musc.model.scenarios import full_qpos

  li, k = limiter_index, teaching
  theta = {"original": result.original_theta[li], "teaching": result.teaching["theta"][li, k]}
  theta.update({m: result.theta_rep[li, k, list(names).index(m)]
                for m in video_methods(vid, names)})
  panels = list(theta)
  data = resample(theta["teaching"], keyframe_period, vid.fps)
  force = resample(result.teaching["external_force"][li, k], keyframe_period, vid.fps)
  qpos = {name: np.stack([np.asarray(full_qpos(body, t))
                          for t in resample(theta[name], keyframe_period, vid.fps)])
          for name in panels}
  lookat, distance = frame_camera(body, np.concatenate(list(qpos.values())), width=vid.width,
                                  height=vid.height, azimuth=vid.azimuth,
                                  elevation=vid.elevation)
  distance = distance if vid.distance is None else vid.distance
  try:
    renderer = make_renderer(body, vid.width, vid.height)
  except RenderUnavailable as e:
    return {"rendered": False, "message": f"video skipped: {e}"}
  strips, errors = [], []
  try:
    for name in panels:
      th = resample(theta[name], keyframe_period, vid.fps)
      errors.append(np.rad2deg(np.linalg.norm(data - th, axis=-1)))
      strips.append(render_frames(
          body, qpos[name], width=vid.width, height=vid.height, camera=vid.camera,
          lookat=lookat, azimuth=vid.azimuth, elevation=vid.elevation, distance=distance,
          renderer=renderer, force=force if name == "teaching" else None,
          force_site=body.spec.force_site_id, force_scale=vid.force_scale_m_per_n))
  finally:
    renderer.close()
  frames = np.concatenate(strips, axis=2)  # panels side by side
  push = np.linalg.norm(force, axis=-1)
  # Caption and panels together a multiple of 16 pixels high: H.264 needs it, imageio
  # would otherwise rescale every frame.
  cap_height = -(-(vid.height + 30) // 16) * 16 - vid.height
  captioned = []
  for f in range(len(frames)):
    texts = [f"{name}  t = {f / vid.fps:5.2f} s\n" + (
        f"|F| = {push[f]:5.1f} N" if name == "teaching" else
        f"|theta_data - theta| = {errors[i][f]:5.2f} deg") for i, name in enumerate(panels)]
    cap = caption_strip(frames.shape[2], texts, vid.width, height=cap_height)
    captioned.append(np.concatenate([cap, frames[f]], axis=0))
  out = write_sequence(np.stack(captioned), pathlib.Path(directory), vid.fps,
                       png_frames=vid.png_frames)
  backend = gl_backend()
  return {"rendered": True, "panels": panels, "teaching": k, "limiter_index": li,
          "gl_backend": backend,
          "message": f"{out['frames']} frames ({' | '.join(panels)}) drawn with {backend} in "
                     f"{directory}" + ("" if out["mp4"] else
                                       f" (PNG only: {out.get('mp4_skipped')})"), **out}
