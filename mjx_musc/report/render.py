"""Rendered image sequences of rollouts with MuJoCo's offscreen renderer.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is imported: ``egl`` on a
machine with a GPU driver (headless), ``osmesa`` for CPU software rendering (Debian/Ubuntu
package ``libosmesa6``), ``glfw`` with a display. Where none works,
:func:`task_video` skips the video and says why; everything else in a run is kept.

Frames are drawn from the recorded keyframe joint angles (every 0.2 s), linearly
interpolated to the frame rate; panels side by side (original | teaching | methods).
The task experiments' ``experiment.video`` group (:class:`VideoConfig`, with
:func:`check_video`) is here.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import pathlib
import subprocess
import sys
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from mjx_musc.frames import yaw_quat
from mjx_musc.protocol.tasks import TaskResult, TaskSetup, Variations
from mjx_musc.schema import check_positive
from mjx_musc.sim.body import Body, mocap_poses


@dataclasses.dataclass
class VideoConfig:
  """A task run's rendered image sequences (``experiment.video``; :func:`task_video`).

  Attributes:
    enabled: render (skipped with a message where no OpenGL backend is available).
    methods: the reproductions rendered beside the original and the teaching.
    variation: which variation.
    width: pixels.
    height: pixels.
    camera: a camera of the MJCF (``null``: a free camera looking at the point halfway
      between the object and the model's centre, from ``azimuth``/``elevation``/``distance``).
    azimuth: the free camera's azimuth, deg (90: looking along +y from the arm's side).
    elevation: deg (negative: from above).
    distance: m.
    fps: frames per second (frames between keyframes interpolated).
  """

  enabled: bool = True
  methods: list[str] = dataclasses.field(default_factory=lambda: ["ALL"])
  variation: int = 0
  width: int = 480
  height: int = 360
  camera: str | None = None
  azimuth: float = 60.0
  elevation: float = -20.0
  distance: float = 1.5
  fps: int = 20


def check_video(v: VideoConfig, where: str) -> None:
  """Range checks of the video's size and rate (which variation and methods exist is the
  experiment's check)."""
  check_positive(f"{where}.width", v.width)
  check_positive(f"{where}.height", v.height)
  check_positive(f"{where}.fps", v.fps)


class RenderUnavailable(RuntimeError):
  """No OpenGL context could be made (the message says which backend was tried)."""


def _hint() -> str:
  gl = os.environ.get("MUJOCO_GL")
  return (f"MUJOCO_GL={gl!r}" if gl else "MUJOCO_GL unset (glfw, needs a display)") + (
      "; set MUJOCO_GL=egl on a GPU machine or MUJOCO_GL=osmesa with libosmesa6 installed")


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


@functools.cache
def backend_problem() -> str | None:
  """Why no offscreen OpenGL context can be made here (``None``: one can).

  Probed once per process in a subprocess: a failing backend (GLFW without a display)
  can abort the whole process instead of raising.
  """
  try:
    p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                       timeout=120, env=os.environ.copy())
  except (OSError, subprocess.TimeoutExpired) as e:
    return f"the OpenGL probe did not run ({type(e).__name__}: {e}); {_hint()}"
  if p.returncode == 0:
    return None
  last = [line for line in (p.stderr or p.stdout).strip().splitlines() if line.strip()]
  why = last[-1] if last else f"exit status {p.returncode}"
  return f"no OpenGL context ({why}); {_hint()}"


def make_renderer(body: Body, width: int, height: int) -> mujoco.Renderer:
  """An offscreen renderer, or :class:`RenderUnavailable` naming the backend."""
  if (problem := backend_problem()) is not None:
    raise RenderUnavailable(problem)
  try:
    return mujoco.Renderer(body.mj_model, height=height, width=width)
  except Exception as e:  # noqa: BLE001 - every backend fails differently
    raise RenderUnavailable(f"no OpenGL context ({type(e).__name__}: {e}); {_hint()}") from None


def render_frames(body: Body, qpos: np.ndarray, *, mocap_pos: np.ndarray | None = None,
                  mocap_quat: np.ndarray | None = None, width: int = 480, height: int = 360,
                  camera: str | None = None, lookat: Sequence[float] | None = None,
                  azimuth: float = 60.0, elevation: float = -20.0, distance: float = 1.5,
                  renderer: mujoco.Renderer | None = None) -> np.ndarray:
  """``(F, height, width, 3)`` uint8 images of the body at ``qpos`` ``(F, nq)``.

  Args:
    mocap_pos, mocap_quat: ``(n_mocap, 3/4)`` where the scene's objects are.
    camera: a named camera of the model; ``None``: a free camera at ``lookat``.
    lookat: the free camera's target (default: the model's centre).
    azimuth, elevation, distance: the free camera's view (deg, deg, m).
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


def write_sequence(frames: np.ndarray, directory: pathlib.Path, fps: int) -> dict[str, Any]:
  """PNG frames ``frame_00000.png …`` in ``directory``, and ``video.mp4`` beside them
  where ``imageio`` with ffmpeg is installed."""
  import matplotlib.image

  directory.mkdir(parents=True, exist_ok=True)
  for k, f in enumerate(frames):
    matplotlib.image.imsave(directory / f"frame_{k:05d}.png", f)
  out: dict[str, Any] = {"frames": len(frames), "directory": str(directory), "mp4": None}
  try:
    import imageio.v2 as imageio

    imageio.mimwrite(directory / "video.mp4", list(frames), fps=fps, macro_block_size=8)
    out["mp4"] = str(directory / "video.mp4")
  except Exception as e:  # noqa: BLE001 - imageio or its ffmpeg plugin missing
    out["mp4_skipped"] = f"{type(e).__name__}: {e}"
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
  try:
    renderer = make_renderer(body, vid.width, vid.height)
  except RenderUnavailable as e:
    return {"rendered": False, "message": f"video skipped: {e}"}
  try:
    strips = []
    for name in panels:
      theta = resample(res.theta[i, res.names.index(name)], setup.spec.keyframe_period, vid.fps)
      qpos = np.stack([np.asarray(full_qpos(body, th)) for th in theta])
      strips.append(render_frames(body, qpos, mocap_pos=mocap_pos, mocap_quat=mocap_quat,
                                  width=vid.width, height=vid.height, camera=vid.camera,
                                  lookat=0.5 * (var.object_pos[i] + body.mj_model.stat.center),
                                  azimuth=vid.azimuth, elevation=vid.elevation,
                                  distance=vid.distance, renderer=renderer))
  finally:
    renderer.close()
  frames = np.concatenate(strips, axis=2)  # panels side by side
  out = write_sequence(frames, pathlib.Path(directory), vid.fps)
  return {"rendered": True, "panels": panels, "variation": i,
          "message": f"{out['frames']} frames ({' | '.join(panels)}) in {directory}"
                     + ("" if out["mp4"] else " (PNG only: no imageio/ffmpeg)"), **out}
