"""Config schemas of runs and their strict conversion from YAML/Hydra/OmegaConf nodes.

Hydra composes ``configs/`` (groups ``body``, ``controller``, ``realism``,
``experiment``) into a plain ``DictConfig``; :func:`parse_config` then converts it into
the frozen-shape dataclass :class:`DemoConfig` with :func:`to_dataclass`, which rejects
unknown keys (suggesting the closest valid one) and wrong types, naming the full dotted
key. Range checks that need no model (``experiment.n_scenarios > 0`` …) are in
:func:`validate_demo`; checks that need the MJCF (muscle names, sites) happen when the
body loads (:func:`mjx_musc.sim.body.load_body`).

The schema is validated manually after composition rather than registered with Hydra's
``ConfigStore``: the messages are ours (with suggestions), and the YAML files stay the
single place users read the defaults (``tests/test_config.py`` checks that the YAML and
the dataclass defaults agree).

From a notebook::

  from mjx_musc.runners.config import load_config
  cfg = load_config(["experiment.n_scenarios=4", "realism=off"])
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypeVar

import numpy as np
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from mjx_musc.sim.body import BodyConfig
from mjx_musc.errors import ConfigError
from mjx_musc.schema import is_union, plain, suggest, to_dataclass
from mjx_musc.model.mae import MAEConfig
from mjx_musc.sim.params import BACKEND_CHOICES, ControllerConfig, RealismConfig

T = TypeVar("T")

def _config_dir() -> pathlib.Path:
  checkout = pathlib.Path(__file__).resolve().parents[2] / "configs"
  packaged = pathlib.Path(__file__).resolve().parents[1] / "conf"  # a wheel, if it ships them
  return checkout if checkout.is_dir() or not packaged.is_dir() else packaged


#: Hydra config directory: ``configs/`` of the repository checkout (editable install).
CONFIG_DIR = _config_dir()


@dataclasses.dataclass
class DemoExperimentConfig:
  """The simulation demo: random reachable postures held under random smooth pushes.

  Attributes:
    kind: which experiment runs (``demo``); picks the schema and the run function.
    name: experiment name; default run directories are ``<run.root>/<name>/<timestamp>``.
    n_scenarios: scenarios ``B`` simulated in one batch.
    n_keyframes: keyframes ``T`` per scenario (duration ``T × controller.keyframe_period``).
    max_force: largest mean force of a push, N.
    n_pushes: pushes per scenario.
    push_duration: ``[shortest, longest]`` push duration, s.
    push_bandwidth: highest frequency of the pushes' wobble, Hz.
    force_scale: multiplies every push (a traced parameter).
    f_min: lowest tension of the posture-holding commands, N.
    seed: PRNG seed of postures, pushes and load-cell noise.
    n_plot: scenarios drawn in the figures (the first ``n_plot``).
  """

  kind: Literal["demo"] = "demo"
  name: str = "demo"
  n_scenarios: int = 8
  n_keyframes: int = 50
  max_force: float = 50.0
  n_pushes: int = 2
  push_duration: list[float] = dataclasses.field(default_factory=lambda: [0.5, 2.0])
  push_bandwidth: float = 1.0
  force_scale: float = 1.0
  f_min: float = 20.0
  seed: int = 0
  n_plot: int = 4


@dataclasses.dataclass
class RunDirConfig:
  """Where a run writes its outputs.

  Attributes:
    dir: the run directory; ``None`` makes a fresh ``<root>/<experiment>/<timestamp>``.
      An existing directory holding a completed run is never overwritten.
    root: parent of the default run directories (relative to the working directory).
    jax_cache_dir: JAX persistent compilation cache (``None``: off); reruns of the
      same shapes then skip most of the XLA compile.
    resume: rerun into ``dir`` (e.g. an interrupted ``-m`` sweep, whose jobs write to
      ``<hydra.sweep.dir>/<hydra.sweep.subdir>``): a completed run there is skipped if it
      is the same run (its ``config.yaml`` equals this one outside ``run``; another run
      there is an error), a partial one is emptied and run again
      (:func:`mjx_musc.runs.completed_run`, :func:`mjx_musc.runs.prepare_run_dir`).
    physics_check: ``fail`` (a run whose physics check fails stops, exit 3:
      :mod:`mjx_musc.report.sanity`) or ``warn`` (it goes on, the failure printed and in
      ``metrics.json``; e.g. a deliberately poor body model in a plumbing test).
  """

  dir: str | None = None
  root: str = "runs"
  jax_cache_dir: str | None = None
  resume: bool = False
  physics_check: str = "fail"


@dataclasses.dataclass
class _RunConfigBase:
  """The groups every run config has; each kind adds its ``experiment``."""

  body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
  controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
  realism: RealismConfig = dataclasses.field(default_factory=RealismConfig)
  run: RunDirConfig = dataclasses.field(default_factory=RunDirConfig)
  #: The engine of every forward rollout (:mod:`mjx_musc.sim.rollouts`): ``mjx``, ``c`` (C
  #: MuJoCo on every CPU core) or ``auto`` (``c`` where JAX runs on the CPU, else ``mjx``).
  backend: str = "auto"


@dataclasses.dataclass
class DemoConfig(_RunConfigBase):
  """Top-level config of the demo run (``mjx-musc``)."""

  experiment: DemoExperimentConfig = dataclasses.field(default_factory=DemoExperimentConfig)


@dataclasses.dataclass
class MAEDataConfig:
  """Training data of the MAE (:func:`mjx_musc.model.datasets.collect`).

  Attributes:
    n_scenarios: rollouts of random keyframed motions with pushes and rest phases.
    n_keyframes: keyframes per rollout (one ``(θ, f, l)`` sample each).
    batch_size: rollouts per compiled batch.
    keyframes_per_target: keyframes per random target posture.
    move_keyframes: keyframes the command takes to reach a new target.
    f_min_range: ``[lo, hi]`` range of the per-target co-contraction level, N.
    max_force: largest push norm, N.
    no_force_fraction: share of rollouts without pushes.
    n_pushes: pushes per rollout.
    split: ``[train, val, test]`` fractions, split by rollout (scenario).
    analytic_samples: samples of the nominal geometric model ``l = L(θ) − g⁻¹(f)``
      added to the training set (the paper's initial MAE comes from the geometric
      model); 0 trains on the rollouts alone.
  """

  n_scenarios: int = 384
  n_keyframes: int = 50
  batch_size: int = 128
  keyframes_per_target: int = 5
  move_keyframes: int = 2
  f_min_range: list[float] = dataclasses.field(default_factory=lambda: [15.0, 60.0])
  max_force: float = 50.0
  no_force_fraction: float = 0.25
  n_pushes: int = 3
  split: list[float] = dataclasses.field(default_factory=lambda: [0.8, 0.1, 0.1])
  analytic_samples: int = 20000


@dataclasses.dataclass
class MAECtrlConfig:
  """Closed-loop check of CTRL (:func:`mjx_musc.model.body_model.ctrl` through the MAE).

  Attributes:
    n_postures: random reachable targets ``θ_ref``.
    f_min: lower tension bound of the tension solve, N.
    iterations: projected-gradient iterations of the solve.
    reg: ``λ`` of the solve's ``‖f‖²`` term.
    move_keyframes: keyframes the command takes from the start posture to ``l_ref``.
    settle_keyframes: keyframes held at ``l_ref`` before ``θ`` is measured.
  """

  n_postures: int = 100
  f_min: float = 20.0
  iterations: int = 400
  reg: float = 1e-6
  move_keyframes: int = 2
  settle_keyframes: int = 15


@dataclasses.dataclass
class MAEOnlineConfig:
  """Online update after the elastic elements degrade (:func:`mjx_musc.model.mae_training.online_update`).

  Attributes:
    enabled: run this stage.
    elastic_degradation: stiffness loss of the simulated elements (the realism knob).
    n_scenarios: rollouts gathered on the degraded arm (half for the update, half for
      the before/after test).
    n_keyframes: keyframes per rollout.
    steps: gradient steps of the update.
    replay_fraction: share of each minibatch replayed from the original training
      rollouts. The learning rate is ``network.online_learning_rate``.
  """

  enabled: bool = True
  elastic_degradation: float = 0.2
  n_scenarios: int = 96
  n_keyframes: int = 50
  steps: int = 1500
  replay_fraction: float = 0.5


@dataclasses.dataclass
class MAEExperimentConfig:
  """Collect data, train the Musculoskeletal AutoEncoder, check EST and CTRL.

  Attributes:
    kind: ``mae``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of data, splits and the closed-loop targets.
    data: training data.
    network: MAE size and training hyperparameters.
    ctrl: closed-loop CTRL check.
    online: online update after elastic degradation.
    n_plot: closed-loop scenarios drawn in the figures.
  """

  kind: Literal["mae"] = "mae"
  name: str = "mae"
  seed: int = 0
  data: MAEDataConfig = dataclasses.field(default_factory=MAEDataConfig)
  network: MAEConfig = dataclasses.field(default_factory=MAEConfig)
  ctrl: MAECtrlConfig = dataclasses.field(default_factory=MAECtrlConfig)
  online: MAEOnlineConfig = dataclasses.field(default_factory=MAEOnlineConfig)
  n_plot: int = 4


@dataclasses.dataclass
class MAERunConfig(_RunConfigBase):
  """Top-level config of the MAE run (``mjx-musc experiment=mae``)."""

  experiment: MAEExperimentConfig = dataclasses.field(default_factory=MAEExperimentConfig)


@dataclasses.dataclass
class MotionConfig:
  """The original motion: waypoints joined by minimum-jerk segments
  (:func:`mjx_musc.protocol.teaching.scripted_motion`).

  Attributes:
    duration: length of the motion, s (``duration / controller.keyframe_period``
      keyframes).
    waypoints: postures as fractions of each joint's posture range (0 = ``posture_low``,
      1 = ``posture_high``), one value per joint of the body.
    times: time of each waypoint, s (increasing).
  """

  duration: float = 14.0
  waypoints: list[list[float]] = dataclasses.field(default_factory=lambda: [
      [0.15, 0.85, 0.75, 0.85, 0.3], [0.15, 0.85, 0.75, 0.85, 0.3],
      [0.5, 0.85, 0.9, 0.5, 0.3], [0.3, 0.95, 0.6, 0.95, 0.3], [0.65, 0.9, 0.95, 0.3, 0.3],
      [0.15, 0.85, 0.75, 0.85, 0.3], [0.15, 0.85, 0.75, 0.85, 0.3]])
  times: list[float] = dataclasses.field(
      default_factory=lambda: [0.0, 1.0, 4.0, 7.0, 10.0, 13.0, 14.0])


@dataclasses.dataclass
class TeachingConfig:
  """The simulated human's pushes during teaching (one random draw per teaching;
  :func:`mjx_musc.sim.human.sample_push_profile`).

  Attributes:
    max_force: largest mean force of a push, N (norm uniform in ``[0, max_force]``,
      direction uniform on the sphere).
    n_pushes: pushes per teaching.
    push_duration: ``[shortest, longest]`` push duration, s.
    push_bandwidth: highest frequency of the pushes' wobble, Hz.
    force_scale: multiplies every push (a traced parameter: sweep it without recompiling).
  """

  max_force: float = 40.0
  n_pushes: int = 3
  push_duration: list[float] = dataclasses.field(default_factory=lambda: [1.5, 4.0])
  push_bandwidth: float = 1.0
  force_scale: float = 1.0


@dataclasses.dataclass
class CtrlSolveConfig:
  """CTRL's tension solve (:func:`mjx_musc.model.body_model.tension_solve`).

  Attributes:
    f_min: lower tension bound, N.
    iterations: projected-gradient iterations.
    reg: ``λ`` of ``‖f‖²``, (N·m)²/N². Small, so that ``f_ref`` balances the gravity
      torque: an unbalanced remainder moves the arm off ``θ_ref`` without any push, and
      the muscle-based methods then compensate that tension difference too.
  """

  f_min: float = 20.0
  iterations: int = 400
  reg: float = 1.0e-8


@dataclasses.dataclass
class OracleConfig:
  """The ORACLE (:mod:`mjx_musc.protocol.oracle`): ``Δl`` found by gradient descent through the
  differentiable reproduction with the hidden ``θ_data`` — the lower bound of muscle-length
  replay, reported beside the methods.

  Attributes:
    enabled: run it (costly: each step is a forward and a backward rollout).
    n_teachings: the first ``K`` teachings of each limiter setting get an ORACLE.
    steps: Adam steps per teaching.
    learning_rate_mm: Adam's step size on ``Δl``, mm (cosine-decayed).
    batch_size: reproductions per compiled call of the descent (memory).
  """

  enabled: bool = False
  n_teachings: int = 4
  steps: int = 30
  learning_rate_mm: float = 0.05
  batch_size: int = 64


@dataclasses.dataclass
class DemonstrationsConfig:
  """Multi-demonstration reproduction (:mod:`mjx_musc.protocol.demonstrations`, the paper's future
  work): each of ``n_corrections`` corrections is taught ``max(counts)`` times, each time
  with the human's force, direction and timing jittered and fresh load-cell noise; the
  first ``D`` demonstrations are combined into one compensation for every ``D`` in
  ``counts``, and ``E`` is measured against the intended correction (its unjittered
  teaching).

  Attributes:
    enabled: run it.
    n_corrections: corrections (the first of the run's pushes).
    counts: numbers of demonstrations ``D`` combined.
    methods: the methods reproduced from the combined data.
    limiter: the limiter setting of the demonstrations.
    force_jitter: relative standard deviation of a demonstration's push force.
    direction_jitter_deg: standard deviation of its push direction, deg.
    timing_jitter: standard deviation of its push start, s.
  """

  enabled: bool = False
  n_corrections: int = 8
  counts: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 4, 8])
  methods: list[str] = dataclasses.field(default_factory=lambda: ["ALL", "NONE", "THETA"])
  limiter: bool = False
  force_jitter: float = 0.15
  direction_jitter_deg: float = 10.0
  timing_jitter: float = 0.1


@dataclasses.dataclass
class ComparisonMAEConfig:
  """The robot's body model for the comparison.

  Attributes:
    checkpoint: directory of a trained MAE (``checkpoint/`` of an ``experiment=mae`` or
      comparison run); ``null`` trains one in this run with ``data`` and ``network``.
    data: training data when training.
    network: network and training hyperparameters when training.
  """

  checkpoint: str | None = None
  data: MAEDataConfig = dataclasses.field(default_factory=MAEDataConfig)
  network: MAEConfig = dataclasses.field(default_factory=MAEConfig)


@dataclasses.dataclass
class ComparisonExperimentConfig:
  """The paper's comparison experiment (§IV-B): N teachings of one motion, every method.

  Attributes:
    kind: ``comparison``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of the pushes, the load-cell noise (and the MAE's data).
    n_teachings: ``N`` random teachings (each taught with every limiter setting).
    methods: compensation methods (:data:`mjx_musc.protocol.compensation.METHODS`).
    limiter: tension-limiter settings of the teachings (``f_max`` etc. from
      ``controller.limiter``); reproductions run with the limiter off.
    body_model: ``mae`` (trained or loaded, ``mae``) or ``exact`` (the nominal analytic
      body: the method's assumptions on the model hold).
    excluded_muscles: muscles left out of the compensation (their ``Δl`` is 0).
    batch_size: rollouts per compiled call (memory bound; the batch is chunked).
    time_chunk: keyframes per rollout segment (``null``: the whole motion in one
      program); long motions then need device memory for ``time_chunk`` keyframes only.
    plot_teaching: the teaching drawn in the single-teaching figures.
    motion: the original motion.
    teaching: the pushes.
    ctrl: CTRL's tension solve.
    mae: the MAE (when ``body_model=mae``).
    oracle: the ORACLE beside the methods.
    demonstrations: the multi-demonstration stage.
  """

  kind: Literal["comparison"] = "comparison"
  name: str = "comparison"
  seed: int = 0
  n_teachings: int = 16
  methods: list[str] = dataclasses.field(default_factory=lambda: [
      "ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"])
  limiter: list[bool] = dataclasses.field(default_factory=lambda: [False, True])
  body_model: str = "mae"
  excluded_muscles: list[str] = dataclasses.field(default_factory=list)
  batch_size: int = 4096
  time_chunk: int | None = None
  plot_teaching: int = 0
  motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
  teaching: TeachingConfig = dataclasses.field(default_factory=TeachingConfig)
  ctrl: CtrlSolveConfig = dataclasses.field(default_factory=CtrlSolveConfig)
  mae: ComparisonMAEConfig = dataclasses.field(default_factory=ComparisonMAEConfig)
  oracle: OracleConfig = dataclasses.field(default_factory=OracleConfig)
  demonstrations: DemonstrationsConfig = dataclasses.field(default_factory=DemonstrationsConfig)


@dataclasses.dataclass
class ComparisonRunConfig(_RunConfigBase):
  """Top-level config of the comparison run (``mjx-musc``, the main job)."""

  experiment: ComparisonExperimentConfig = dataclasses.field(
      default_factory=ComparisonExperimentConfig)


#: Sweep axes that are traced parameters (vmapped in one compiled program). Other keys
#: change shapes or the body model: sweep them as Hydra multirun jobs (``-m``).
SWEEP_AXES: tuple[str, ...] = (
    "controller.stiffness", "controller.f_bias", "controller.limiter.f_max",
    "controller.limiter.c_minus_mm", "controller.limiter.c_plus_mm",
    "controller.limiter.c_gain_mm", "realism.joint_friction", "realism.joint_friction_velocity",
    "realism.tendon_friction", "realism.tendon_friction_velocity", "realism.sensor_noise_std",
    "realism.sensor_bias", "realism.elastic_degradation", "experiment.teaching.force_scale")


def _default_axes() -> dict[str, Any]:
  return {"controller": {"limiter": {"f_max": [60.0, 80.0, 100.0, 150.0]},
                         "stiffness": [2.5e4, 5.0e4, 1.0e5, 2.0e5]},
          "experiment": {"teaching": {"force_scale": [0.5, 1.0, 1.5, 2.0]}}}


@dataclasses.dataclass
class SweepExperimentConfig(ComparisonExperimentConfig):
  """A parameter sweep of the comparison experiment (:mod:`mjx_musc.runners.sweep`).

  Every point replays the comparison (same motion, pushes and noise draws, the body
  model trained once on the base config or loaded) with its parameter values; all points
  run as one batch through one compiled program.

  Attributes:
    kind: ``sweep``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    axes: nested mapping of config keys (:data:`SWEEP_AXES`) to value lists, e.g.
      ``{controller: {limiter: {f_max: [60, 100]}}}`` for ``controller.limiter.f_max``.
    grid: ``true``: every combination of the axes' values; ``false``: the ``k``-th values
      of all axes together (equal lengths).
    teachings: also tabulate ``E`` over the first ``n`` teachings for each ``n`` here
      (the number-of-teachings axis; each ``n <= n_teachings``); ``n_teachings`` itself
      is always included.
  """

  kind: Literal["sweep"] = "sweep"  # type: ignore[assignment]
  name: str = "sweep"
  n_teachings: int = 64
  axes: dict[str, Any] = dataclasses.field(default_factory=_default_axes)
  grid: bool = True
  teachings: list[int] = dataclasses.field(default_factory=lambda: [4, 16])


@dataclasses.dataclass
class SweepRunConfig(_RunConfigBase):
  """Top-level config of a sweep run (``mjx-musc experiment=sweep``)."""

  experiment: SweepExperimentConfig = dataclasses.field(default_factory=SweepExperimentConfig)


@dataclasses.dataclass
class TaskPathConfig:
  """The task's tool-site path, planned on the object's nominal pose.

  Attributes:
    duration: length of the motion, s (a multiple of ``controller.keyframe_period``).
    waypoints: ``(W, 3)`` positions of the first IK site (the tool: ``hand`` or
      ``pen_tip``) in the object's frame, m; minimum-jerk straight segments between them.
    times: time of each waypoint, s (increasing).
  """

  duration: float = 12.0
  waypoints: list[list[float]] = dataclasses.field(default_factory=lambda: [
      [0.02, -0.02, 0.25], [0.02, -0.02, 0.181], [-0.1, -0.02, 0.181], [-0.16, -0.02, 0.22],
      [-0.151, -0.02, 0.12], [-0.151, -0.02, -0.02], [-0.2, -0.02, -0.02],
      [-0.2, -0.02, -0.02]])
  times: list[float] = dataclasses.field(
      default_factory=lambda: [0.0, 1.5, 4.0, 5.0, 6.0, 10.0, 11.0, 12.0])


@dataclasses.dataclass
class IKConfig:
  """Damped-least-squares IK of the path (:func:`mjx_musc.protocol.ik.solve_ik`).

  Attributes:
    sites: sites placed on the path; the first is the tool, the others hold it in an
      orientation (e.g. ``[pen_tip, hand]``: the hand behind the pen's tip).
    offsets: per site, its target's offset from the path point in the object's frame, m.
    weights: per site, the weight of its error.
    tolerance: per site, the largest miss before a target counts as unreachable, m.
    rest: rest posture of the null-space term as fractions of each joint's posture range
      (``null``: the middle).
    damping: ``λ`` of the damped least squares, m.
    rest_gain: ``α`` of the null-space pull toward ``rest``.
    iterations: iterations per path point.
  """

  sites: list[str] = dataclasses.field(default_factory=lambda: ["hand"])
  offsets: list[list[float]] = dataclasses.field(default_factory=lambda: [[0.0, 0.0, 0.0]])
  weights: list[float] = dataclasses.field(default_factory=lambda: [1.0])
  tolerance: list[float] = dataclasses.field(default_factory=lambda: [0.002])
  rest: list[float] | None = None
  damping: float = 0.02
  rest_gain: float = 0.05
  iterations: int = 60


@dataclasses.dataclass
class GuideConfig:
  """The simulated human's guidance during teaching: an impedance hand at
  ``body.force_site`` pulling it toward a modified path (:class:`mjx_musc.sim.human.ImpedanceHand`).

  Attributes:
    shape: ``press``: the planned path pushed ``depth`` beyond the surface along
      ``normal`` (wiping: onto the vertical face); ``circle``: a circle of ``radius``
      about ``center`` in the plane of ``axes``, ``depth`` beyond the surface (drawing).
    hold: ``[take hold, let go]`` times, s; a circle is traced once in this window.
    normal: into the surface, in the object's frame (unit vector).
    depth: ``[low, high]`` m, per variation uniform: how far beyond the surface the hand
      pulls (the pressing force).
    stiffness: ``[low, high]`` N/m, per variation uniform.
    damping: N·s/m.
    max_force: norm limit of the guiding force, N.
    center: circle centre on the surface, object frame, m.
    radius: circle radius, m.
    axes: two unit vectors spanning the circle's plane, object frame.
    start_angle_deg: angle of the circle's first point (from ``axes[0]`` toward
      ``axes[1]``), degrees.
  """

  shape: Literal["press", "circle"] = "press"
  hold: list[float] = dataclasses.field(default_factory=lambda: [5.6, 10.4])
  normal: list[float] = dataclasses.field(default_factory=lambda: [1.0, 0.0, 0.0])
  depth: list[float] = dataclasses.field(default_factory=lambda: [0.02, 0.04])
  stiffness: list[float] = dataclasses.field(default_factory=lambda: [600.0, 1200.0])
  damping: float = 10.0
  max_force: float = 50.0
  center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
  radius: float = 0.04
  axes: list[list[float]] = dataclasses.field(
      default_factory=lambda: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
  start_angle_deg: float = -135.0


@dataclasses.dataclass
class VariationConfig:
  """Random variations of the task, one draw per variation (the robot plans on the
  nominal object pose; the teacher and the physics see the varied one).

  Attributes:
    position: half-widths of the uniform offset of the object's position (x, y, z), m.
    position_center: the mean of that offset (x, y, z), m, world axes like ``position``
      (where the object stands on average minus its nominal pose: a systematic pose or
      body-model error the plan does not know; ``[0, 0, 0]``: centred on the plan).
    yaw_deg: half-width of the uniform rotation of the object about the vertical, deg.
  """

  position: list[float] = dataclasses.field(default_factory=lambda: [0.015, 0.01, 0.01])
  position_center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
  yaw_deg: float = 2.0


@dataclasses.dataclass
class VideoConfig:
  """Rendered image sequences (:mod:`mjx_musc.report.render`, MuJoCo's offscreen renderer).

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


@dataclasses.dataclass
class TaskExperimentConfig:
  """A task experiment (paper §IV-C box wiping, §IV-D drawing; :mod:`mjx_musc.protocol.tasks`).

  Attributes:
    kind: ``wiping`` or ``drawing``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of the variations, the load-cell noise (and the MAE's data).
    n_variations: random variations (object pose, guidance stiffness and depth, noise).
    methods: compensation methods (:data:`mjx_musc.protocol.compensation.METHODS`).
    masked_methods: methods also reproduced with ``masked_muscles`` left out of the
      compensation (rows ``<method>-mask``; the paper left two elbow muscles out).
    masked_muscles: the muscles those rows leave out.
    excluded_muscles: muscles left out of every method's compensation.
    limiter: the tension limiter during teaching (reproductions run with it off).
    f_max: the limiter's tension threshold for this task, N (``null``:
      ``controller.limiter.f_max``).
    body_model: ``mae`` or ``exact``.
    batch_size: rollouts per compiled call.
    object: the scene's mocap body the task works on (its pose varies).
    window: ``[start, end]`` s: the evaluated part of the motion (wiping: the vertical
      face's stroke; drawing: the drawing).
    contact_threshold: normal force above which the tool counts as in contact, N.
    plot_variation: the variation drawn in the single-variation figures.
    path: the tool path.
    ik: its inverse kinematics.
    guide: the teacher's guidance.
    variation: the random variations.
    video: rendered image sequences.
    ctrl: CTRL's tension solve.
    mae: the MAE (when ``body_model=mae``); trained on the body with contacts disabled.
  """

  kind: Literal["wiping", "drawing"] = "wiping"
  name: str = "wiping"
  seed: int = 0
  n_variations: int = 8
  methods: list[str] = dataclasses.field(default_factory=lambda: [
      "ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"])
  masked_methods: list[str] = dataclasses.field(default_factory=list)
  masked_muscles: list[str] = dataclasses.field(default_factory=list)
  excluded_muscles: list[str] = dataclasses.field(default_factory=list)
  limiter: bool = False
  f_max: float | None = None
  body_model: str = "mae"
  batch_size: int = 4096
  object: str = "box"
  window: list[float] = dataclasses.field(default_factory=lambda: [6.2, 10.0])
  contact_threshold: float = 0.5
  plot_variation: int = 0
  path: TaskPathConfig = dataclasses.field(default_factory=TaskPathConfig)
  ik: IKConfig = dataclasses.field(default_factory=IKConfig)
  guide: GuideConfig = dataclasses.field(default_factory=GuideConfig)
  variation: VariationConfig = dataclasses.field(default_factory=VariationConfig)
  video: VideoConfig = dataclasses.field(default_factory=VideoConfig)
  ctrl: CtrlSolveConfig = dataclasses.field(default_factory=CtrlSolveConfig)
  mae: ComparisonMAEConfig = dataclasses.field(default_factory=ComparisonMAEConfig)


@dataclasses.dataclass
class TaskRunConfig(_RunConfigBase):
  """Top-level config of a task run (``mjx-musc experiment=wiping`` / ``drawing``)."""

  experiment: TaskExperimentConfig = dataclasses.field(default_factory=TaskExperimentConfig)


RunConfig = DemoConfig | MAERunConfig | ComparisonRunConfig | SweepRunConfig | TaskRunConfig

#: ``experiment.kind`` → top-level schema. The run functions are in :data:`RUNNERS`.
SCHEMAS: dict[str, type] = {"demo": DemoConfig, "mae": MAERunConfig,
                            "comparison": ComparisonRunConfig, "sweep": SweepRunConfig,
                            "wiping": TaskRunConfig, "drawing": TaskRunConfig}
#: ``experiment.kind`` → ``module:function`` that runs it (imported when used).
RUNNERS: dict[str, str] = {"demo": "mjx_musc.runners.demo:run_demo",
                           "mae": "mjx_musc.runners.mae:run_mae",
                           "comparison": "mjx_musc.runners.comparison:run_comparison",
                           "sweep": "mjx_musc.runners.sweep:run_sweep",
                           "wiping": "mjx_musc.runners.tasks:run_task",
                           "drawing": "mjx_musc.runners.tasks:run_task"}


_OVERRIDE_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def check_override_keys(args: Sequence[str], cls: type | None = None) -> None:
  """Check the keys of plain ``key=value`` command-line overrides against the schema.

  Hydra rejects an unknown key too, but without a suggestion; this names the full key
  and the closest valid one. Arguments that are options (``-m``, ``--cfg``), appends
  (``+key=``), deletions (``~key``), ``hydra.*`` keys, config-group choices
  (``body=arm_box``, ``body/...``) and keys inside free-form mappings
  (``body.unit_overrides.*``) are left to Hydra.

  Without ``cls`` the schema is the one of the chosen experiment (an
  ``experiment=<option>`` argument, read from ``configs/experiment/<option>.yaml``);
  an option that is not there (e.g. from ``--config-dir``) leaves its keys to Hydra.

  Raises:
    ConfigError: for the first unknown key.
  """
  if cls is None:
    kind = _chosen_kind(args)
    if kind is None:
      args = [a for a in args if not a.split("=", 1)[0].startswith("experiment.")]
    cls = SCHEMAS.get(kind or "comparison", ComparisonRunConfig)
  groups = {f.name for f in dataclasses.fields(cls) if dataclasses.is_dataclass(f.type)
            or dataclasses.is_dataclass(typing.get_type_hints(cls).get(f.name))}
  for arg in args:
    if arg.startswith(("-", "+", "~")) or "=" not in arg:
      continue
    key = arg.split("=", 1)[0]
    if not _OVERRIDE_KEY.fullmatch(key) or key.startswith("hydra.") or key == "hydra":
      continue
    parts = key.split(".")
    if len(parts) == 1 and (parts[0] in groups or (CONFIG_DIR / parts[0]).is_dir()):
      _check_group_choice(parts[0], arg.split("=", 1)[1])
      continue  # a config-group choice (also presets such as body_model=exact)
    tp: Any = cls
    for i, part in enumerate(parts):
      while is_union(tp):
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
      if not dataclasses.is_dataclass(tp):
        break  # inside a free-form mapping or a scalar: Hydra decides
      hints = typing.get_type_hints(tp)
      names = [f.name for f in dataclasses.fields(tp)]
      if part not in names:
        where = ".".join(parts[: i + 1])
        parent = ".".join(parts[:i]) or "the config"
        raise ConfigError(f"{where}: unknown key{suggest(part, names)} (valid keys of "
                          f"{parent}: {', '.join(names)})")
      tp = hints[part]


def _check_group_choice(group: str, value: str) -> None:
  """``group=option`` (or a multirun list ``a,b``) names YAML files of ``configs/<group>/``;
  Hydra's own message for a missing one spans many lines and exits 1."""
  folder = CONFIG_DIR / group
  if not folder.is_dir() or any(c in value for c in "[]{}()'\"$"):
    return  # a group outside configs/ (--config-dir) or an expression: Hydra decides
  options = sorted(p.stem for p in folder.glob("*.yaml"))
  for option in value.split(","):
    option = option.strip()
    if option and option != "null" and option not in options:
      raise ConfigError(f"{group}={option}: no such option{suggest(option, options)} "
                        f"(options in configs/{group}/: {', '.join(options)})")


def default_experiment() -> str:
  """The ``experiment`` option of the defaults list of ``configs/config.yaml``."""
  try:
    defaults = OmegaConf.load(CONFIG_DIR / "config.yaml").get("defaults", [])
  except (OSError, OmegaConfBaseException):
    return "comparison"
  for item in defaults:
    if isinstance(item, Mapping) and "experiment" in item:
      return str(item["experiment"])
  return "comparison"


def _chosen_kind(args: Sequence[str]) -> str | None:
  """``experiment.kind`` of the ``experiment=<option>`` override (default: the option of
  ``configs/config.yaml``); ``None`` if the option's YAML is not in :data:`CONFIG_DIR`
  or names no known kind."""
  option = default_experiment()
  for arg in args:
    if arg.startswith("experiment="):
      option = arg.split("=", 1)[1]
  for _ in range(8):  # a preset (e.g. regime) takes its kind from its defaults' experiment
    path = CONFIG_DIR / "experiment" / f"{option}.yaml"
    if not path.is_file():
      return None
    try:
      node = OmegaConf.load(path)
    except (OSError, OmegaConfBaseException):
      return None
    if "kind" in node:
      break
    parents = [d for d in node.get("defaults", []) if isinstance(d, str) and d != "_self_"
               and (CONFIG_DIR / "experiment" / f"{d}.yaml").is_file()]
    if not parents:
      break
    option = parents[0]
  kind = node.get("kind", "demo")
  return kind if kind in SCHEMAS else None


def _positive(where: str, value: float) -> None:
  if not value > 0:
    raise ConfigError(f"{where} must be > 0, got {value}")


def _nonneg(where: str, value: float) -> None:
  if not value >= 0:
    raise ConfigError(f"{where} must be >= 0, got {value}")


def validate_demo(cfg: DemoConfig) -> DemoConfig:
  """Range checks of the demo config that need no model; returns ``cfg``.

  Raises:
    ConfigError: naming the field.
  """
  _check_common(cfg)
  e = cfg.experiment
  for key in ("n_scenarios", "n_keyframes", "n_pushes"):
    _positive(f"experiment.{key}", getattr(e, key))
  for key in ("max_force", "push_bandwidth", "force_scale", "f_min", "n_plot"):
    _nonneg(f"experiment.{key}", getattr(e, key))
  if len(e.push_duration) != 2:
    raise ConfigError(f"experiment.push_duration must be [shortest, longest], got "
                      f"{e.push_duration}")
  lo, hi = e.push_duration
  if not 0 < lo <= hi:
    raise ConfigError(f"experiment.push_duration must satisfy 0 < shortest <= longest, "
                      f"got {e.push_duration}")
  return cfg


def _check_common(cfg: _RunConfigBase) -> None:
  e = cfg.experiment
  if not re.fullmatch(r"[A-Za-z0-9_.\-]+", e.name) or e.name in (".", ".."):
    raise ConfigError(f"experiment.name must be a plain directory name "
                      f"(letters, digits, '_', '-', '.'), got {e.name!r}")
  if not 0 <= e.seed < 2**32:
    raise ConfigError(f"experiment.seed must be in [0, 2**32), got {e.seed}")
  _positive("controller.control_period", cfg.controller.control_period)
  _positive("controller.keyframe_period", cfg.controller.keyframe_period)
  if not cfg.run.root:
    raise ConfigError("run.root must not be empty")
  if cfg.run.dir is not None and not cfg.run.dir:
    raise ConfigError("run.dir must be null or a path, got ''")
  if cfg.backend not in BACKEND_CHOICES:
    raise ConfigError(f"backend must be one of {', '.join(BACKEND_CHOICES)}, got "
                      f"{cfg.backend!r}")
  if cfg.run.physics_check not in ("fail", "warn"):
    raise ConfigError(f"run.physics_check must be 'fail' or 'warn', got "
                      f"{cfg.run.physics_check!r}")


def _range_pair(where: str, pair: Sequence[float], *, strict_low: bool) -> None:
  if len(pair) != 2:
    raise ConfigError(f"{where} must be [low, high], got {list(pair)}")
  lo, hi = pair
  if not ((0 < lo) if strict_low else (0 <= lo)) or not lo <= hi:
    raise ConfigError(f"{where} must satisfy {'0 <' if strict_low else '0 <='} low <= high, "
                      f"got {list(pair)}")


def _validate_mae_parts(where: str, d: MAEDataConfig) -> None:
  for key in ("n_scenarios", "n_keyframes", "batch_size", "keyframes_per_target", "n_pushes"):
    _positive(f"{where}.{key}", getattr(d, key))
  for key in ("move_keyframes", "max_force", "analytic_samples"):
    _nonneg(f"{where}.{key}", getattr(d, key))
  if d.move_keyframes > d.keyframes_per_target:
    raise ConfigError(f"{where}.move_keyframes must be <= keyframes_per_target "
                      f"({d.keyframes_per_target}), got {d.move_keyframes}")
  if not 0 <= d.no_force_fraction <= 1:
    raise ConfigError(f"{where}.no_force_fraction must be in [0, 1], got "
                      f"{d.no_force_fraction}")
  _range_pair(f"{where}.f_min_range", d.f_min_range, strict_low=False)
  if (len(d.split) != 3 or any(v < 0 for v in d.split) or abs(sum(d.split) - 1) > 1e-6
          or d.split[0] <= 0 or d.split[2] <= 0):
    raise ConfigError(f"{where}.split must be [train, val, test] fractions >= 0 "
                      f"summing to 1 with train, test > 0, got {d.split}")


def validate_mae(cfg: MAERunConfig) -> MAERunConfig:
  """Range checks of the MAE run config that need no model; returns ``cfg``.

  Raises:
    ConfigError: naming the field.
  """
  _check_common(cfg)
  e = cfg.experiment
  d, c, o = e.data, e.ctrl, e.online
  _validate_mae_parts("experiment.data", d)
  for key in ("n_postures", "iterations", "settle_keyframes"):
    _positive(f"experiment.ctrl.{key}", getattr(c, key))
  for key in ("f_min", "reg", "move_keyframes"):
    _nonneg(f"experiment.ctrl.{key}", getattr(c, key))
  if o.enabled:
    if not 0 < o.elastic_degradation < 1:
      raise ConfigError(f"experiment.online.elastic_degradation must be in (0, 1), got "
                        f"{o.elastic_degradation}")
    for key in ("n_scenarios", "n_keyframes", "steps"):
      _positive(f"experiment.online.{key}", getattr(o, key))
    if o.n_scenarios < 2:
      raise ConfigError(f"experiment.online.n_scenarios must be >= 2 (update and test "
                        f"halves), got {o.n_scenarios}")
    if not 0 <= o.replay_fraction < 1:
      raise ConfigError(f"experiment.online.replay_fraction must be in [0, 1), got "
                        f"{o.replay_fraction}")
  _nonneg("experiment.n_plot", e.n_plot)
  return cfg


def validate_comparison(cfg: ComparisonRunConfig) -> ComparisonRunConfig:
  """Range checks of the comparison config that need no model; returns ``cfg``.

  The checkpoint directory must exist (``experiment.mae.checkpoint``); muscle names and
  the waypoints' length are checked against the body when it loads.

  Raises:
    ConfigError: naming the field.
  """
  from mjx_musc.protocol.compensation import get_methods

  _check_common(cfg)
  e = cfg.experiment
  if int(e.n_teachings) != e.n_teachings or e.n_teachings <= 0:
    raise ConfigError(f"experiment.n_teachings must be a positive integer, got {e.n_teachings}")
  _positive("experiment.batch_size", e.batch_size)
  if e.time_chunk is not None:
    _positive("experiment.time_chunk", e.time_chunk)
  if not e.methods:
    raise ConfigError("experiment.methods: list at least one method")
  try:
    get_methods(e.methods)
  except ConfigError as err:
    raise ConfigError(f"experiment.methods: {err}") from None
  if not e.limiter or len(set(e.limiter)) != len(e.limiter):
    raise ConfigError(f"experiment.limiter must list distinct settings (false: off, true: on), "
                      f"got {e.limiter}")
  if not 0 <= e.plot_teaching < e.n_teachings:
    raise ConfigError(f"experiment.plot_teaching must be in [0, n_teachings), got "
                      f"{e.plot_teaching}")
  _positive("experiment.motion.duration", e.motion.duration)
  t = e.teaching
  _nonneg("experiment.teaching.max_force", t.max_force)
  _positive("experiment.teaching.n_pushes", t.n_pushes)
  _nonneg("experiment.teaching.push_bandwidth", t.push_bandwidth)
  _range_pair("experiment.teaching.push_duration", t.push_duration, strict_low=True)
  _nonneg("experiment.ctrl.f_min", e.ctrl.f_min)
  _positive("experiment.ctrl.iterations", e.ctrl.iterations)
  _nonneg("experiment.ctrl.reg", e.ctrl.reg)
  _check_oracle(e)
  _check_demonstrations(e)
  _check_mae_source(e)
  return cfg


def _check_oracle(e: ComparisonExperimentConfig) -> None:
  o = e.oracle
  if not o.enabled:
    return
  if int(o.n_teachings) != o.n_teachings or not 1 <= o.n_teachings <= e.n_teachings:
    raise ConfigError(f"experiment.oracle.n_teachings must be an integer in [1, "
                      f"n_teachings={e.n_teachings}], got {o.n_teachings}")
  _positive("experiment.oracle.steps", o.steps)
  _positive("experiment.oracle.learning_rate_mm", o.learning_rate_mm)
  _positive("experiment.oracle.batch_size", o.batch_size)


def _check_demonstrations(e: ComparisonExperimentConfig) -> None:
  from mjx_musc.protocol.compensation import get_methods

  d = e.demonstrations
  if not d.enabled:
    return
  if int(d.n_corrections) != d.n_corrections or not 1 <= d.n_corrections <= e.n_teachings:
    raise ConfigError(f"experiment.demonstrations.n_corrections must be an integer in [1, "
                      f"n_teachings={e.n_teachings}], got {d.n_corrections}")
  if (not d.counts or any(int(c) != c or c < 1 for c in d.counts)
      or list(d.counts) != sorted(set(d.counts))):
    raise ConfigError(f"experiment.demonstrations.counts must be increasing positive "
                      f"integers, got {d.counts}")
  try:
    get_methods(d.methods)
  except ConfigError as err:
    raise ConfigError(f"experiment.demonstrations.methods: {err}") from None
  for key in ("force_jitter", "direction_jitter_deg", "timing_jitter"):
    _nonneg(f"experiment.demonstrations.{key}", getattr(d, key))


def sweep_axes(axes: Mapping[str, Any], prefix: str = "experiment.axes") -> dict[str, list[float]]:
  """The sweep axes as ``{dotted key: values}`` from their nested mapping.

  Raises:
    ConfigError: naming an axis that is not a traced parameter (:data:`SWEEP_AXES`) or
      whose values are not a non-empty list of distinct numbers.
  """
  flat: dict[str, list[float]] = {}
  for key, value in axes.items():
    where = f"{prefix}.{key}"
    if isinstance(value, Mapping):
      flat.update(sweep_axes(value, where))
      continue
    path = where.removeprefix("experiment.axes.")
    if path not in SWEEP_AXES:
      raise ConfigError(f"{where}: not a sweepable parameter{suggest(path, SWEEP_AXES)}; "
                        f"axes vmapped in one program are {list(SWEEP_AXES)} (keys that "
                        "change shapes or the body model, e.g. experiment.n_teachings or "
                        "experiment.mae.network.hidden_sizes, are Hydra multirun jobs: "
                        "mjx-musc -m ...)")
    if (not isinstance(value, (list, tuple)) or not value
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
      raise ConfigError(f"{where}: expected a non-empty list of numbers, got {value!r}")
    if len(set(value)) != len(value):
      raise ConfigError(f"{where}: values must be distinct, got {list(value)}")
    flat[path] = [float(v) for v in value]
  return flat


def validate_sweep(cfg: SweepRunConfig) -> SweepRunConfig:
  """Range checks of a sweep config (those of the comparison, then the axes).

  Raises:
    ConfigError: naming the field.
  """
  validate_comparison(cfg)  # type: ignore[arg-type]
  e = cfg.experiment
  axes = sweep_axes(e.axes)
  if not axes:
    raise ConfigError("experiment.axes: list at least one parameter axis")
  if not e.grid and len({len(v) for v in axes.values()}) > 1:
    raise ConfigError(f"experiment.axes: with experiment.grid=false every axis needs the same "
                      f"number of values, got {({k: len(v) for k, v in axes.items()})}")
  for n in e.teachings:
    if int(n) != n or not 0 < n <= e.n_teachings:
      raise ConfigError(f"experiment.teachings: each must be in [1, n_teachings = "
                        f"{e.n_teachings}], got {n}")
  return cfg


def _check_mae_source(e: Any) -> None:
  if e.body_model not in ("mae", "exact"):
    raise ConfigError(f"experiment.body_model must be 'mae' or 'exact', got {e.body_model!r}")
  if e.body_model == "mae":
    if e.mae.checkpoint is not None:
      path = pathlib.Path(e.mae.checkpoint).expanduser()
      if not (path / "mae.json").is_file():
        raise ConfigError(f"experiment.mae.checkpoint: {path} is not an MAE checkpoint "
                          f"(no {path / 'mae.json'}); train one with mjx-musc experiment=mae "
                          "or leave it null to train in this run")
    else:
      _validate_mae_parts("experiment.mae.data", e.mae.data)


def _window(where: str, pair: Sequence[float], duration: float) -> None:
  if len(pair) != 2 or not 0 <= pair[0] < pair[1] <= duration + 1e-9:
    raise ConfigError(f"{where} must be [start, end] with 0 <= start < end <= "
                      f"experiment.path.duration ({duration}), got {list(pair)}")


def _vector(where: str, v: Sequence[float], *, unit: bool = False) -> None:
  if len(v) != 3 or not all(np.isfinite(v)):
    raise ConfigError(f"{where} must be 3 finite numbers, got {list(v)}")
  if unit and abs(float(np.linalg.norm(v)) - 1.0) > 1e-3:
    raise ConfigError(f"{where} must be a unit vector, got {list(v)} (norm "
                      f"{float(np.linalg.norm(v)):.3f})")


def validate_task(cfg: TaskRunConfig) -> TaskRunConfig:
  """Range checks of a task config that need no model; returns ``cfg``.

  Names (sites, the object, muscles) and reachability are checked against the scene
  when it loads (:func:`mjx_musc.protocol.tasks.load_task`).

  Raises:
    ConfigError: naming the field.
  """
  from mjx_musc.protocol.compensation import get_methods

  _check_common(cfg)
  e = cfg.experiment
  if int(e.n_variations) != e.n_variations or e.n_variations <= 0:
    raise ConfigError(f"experiment.n_variations must be a positive integer, got "
                      f"{e.n_variations}")
  _positive("experiment.batch_size", e.batch_size)
  for key in ("methods", "masked_methods"):
    if key == "methods" and not e.methods:
      raise ConfigError("experiment.methods: list at least one method")
    try:
      get_methods(getattr(e, key))
    except ConfigError as err:
      raise ConfigError(f"experiment.{key}: {err}") from None
  if e.masked_methods and not e.masked_muscles:
    raise ConfigError("experiment.masked_muscles: list the muscles the masked_methods leave "
                      "out (or empty masked_methods)")
  if e.f_max is not None:
    _positive("experiment.f_max", e.f_max)
  _check_mae_source(e)
  if not 0 <= e.plot_variation < e.n_variations:
    raise ConfigError(f"experiment.plot_variation must be in [0, n_variations), got "
                      f"{e.plot_variation}")
  _positive("experiment.contact_threshold", e.contact_threshold)
  p = e.path
  _positive("experiment.path.duration", p.duration)
  if not p.waypoints or any(len(w) != 3 for w in p.waypoints):
    raise ConfigError(f"experiment.path.waypoints: expected a list of [x, y, z] points, got "
                      f"{p.waypoints}")
  if len(p.times) != len(p.waypoints):
    raise ConfigError(f"experiment.path.times: expected {len(p.waypoints)} times (one per "
                      f"waypoint), got {len(p.times)}")
  if any(b <= a for a, b in zip(p.times, p.times[1:])) or p.times[0] < 0:
    raise ConfigError(f"experiment.path.times must increase from >= 0, got {p.times}")
  _window("experiment.window", e.window, p.duration)
  _window("experiment.guide.hold", e.guide.hold, p.duration)
  k = e.ik
  if not k.sites:
    raise ConfigError("experiment.ik.sites: list at least the tool site")
  for key in ("offsets", "weights", "tolerance"):
    if len(getattr(k, key)) != len(k.sites):
      raise ConfigError(f"experiment.ik.{key}: expected {len(k.sites)} entries (one per "
                        f"site of experiment.ik.sites), got {len(getattr(k, key))}")
  for i, o in enumerate(k.offsets):
    _vector(f"experiment.ik.offsets[{i}]", o)
  for key in ("weights", "tolerance"):
    if any(v <= 0 for v in getattr(k, key)):
      raise ConfigError(f"experiment.ik.{key} must be > 0, got {getattr(k, key)}")
  if k.rest is not None and (any(not 0 <= v <= 1 for v in k.rest)):
    raise ConfigError(f"experiment.ik.rest: fractions of the posture range in [0, 1], got "
                      f"{k.rest}")
  _positive("experiment.ik.iterations", k.iterations)
  _nonneg("experiment.ik.damping", k.damping)
  _nonneg("experiment.ik.rest_gain", k.rest_gain)
  g = e.guide
  if g.shape not in ("press", "circle"):
    raise ConfigError(f"experiment.guide.shape must be 'press' or 'circle', got {g.shape!r}")
  _vector("experiment.guide.normal", g.normal, unit=True)
  _range_pair("experiment.guide.depth", g.depth, strict_low=False)
  _range_pair("experiment.guide.stiffness", g.stiffness, strict_low=False)
  _nonneg("experiment.guide.damping", g.damping)
  _positive("experiment.guide.max_force", g.max_force)
  if g.shape == "circle":
    _positive("experiment.guide.radius", g.radius)
    _vector("experiment.guide.center", g.center)
    if len(g.axes) != 2:
      raise ConfigError(f"experiment.guide.axes: two unit vectors, got {g.axes}")
    for i, a in enumerate(g.axes):
      _vector(f"experiment.guide.axes[{i}]", a, unit=True)
    if abs(float(np.dot(g.axes[0], g.axes[1]))) > 1e-3:
      raise ConfigError(f"experiment.guide.axes must be orthogonal, got {g.axes}")
  v = e.variation
  if len(v.position) != 3 or any(x < 0 for x in v.position):
    raise ConfigError(f"experiment.variation.position: 3 half-widths >= 0 (m), got "
                      f"{v.position}")
  _vector("experiment.variation.position_center", v.position_center)
  _nonneg("experiment.variation.yaw_deg", v.yaw_deg)
  vid = e.video
  _positive("experiment.video.width", vid.width)
  _positive("experiment.video.height", vid.height)
  _positive("experiment.video.fps", vid.fps)
  if not 0 <= vid.variation < e.n_variations:
    raise ConfigError(f"experiment.video.variation must be in [0, n_variations), got "
                      f"{vid.variation}")
  unknown = [m for m in vid.methods
             if m not in e.methods and m not in [f"{x}-mask" for x in e.masked_methods]]
  if unknown:
    raise ConfigError(f"experiment.video.methods: {unknown} are not reproduced in this run "
                      f"(experiment.methods / masked_methods)")
  _nonneg("experiment.ctrl.f_min", e.ctrl.f_min)
  _positive("experiment.ctrl.iterations", e.ctrl.iterations)
  _nonneg("experiment.ctrl.reg", e.ctrl.reg)
  return cfg


#: ``experiment.kind`` → its range checks.
VALIDATORS: dict[str, Any] = {"demo": validate_demo, "mae": validate_mae,
                              "comparison": validate_comparison, "sweep": validate_sweep,
                              "wiping": validate_task, "drawing": validate_task}


def experiment_kind(node: Any) -> str:
  """``experiment.kind`` of a config node (dict, OmegaConf or dataclass; default
  comparison, the main job).

  Raises:
    ConfigError: for an unknown kind.
  """
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    return node.experiment.kind
  node = plain(node, "") if node is not None else {}
  exp = node.get("experiment", {}) if isinstance(node, Mapping) else {}
  kind = exp.get("kind", "comparison") if isinstance(exp, Mapping) else "comparison"
  if kind not in SCHEMAS:
    raise ConfigError(f"experiment.kind: must be one of {list(SCHEMAS)}, got {kind!r}"
                      f"{suggest(str(kind), list(SCHEMAS))}")
  return kind


def parse_config(node: Any) -> RunConfig:
  """A validated run config from a composed Hydra config, dict or dataclass.

  The schema is chosen by ``experiment.kind`` (:data:`SCHEMAS`; default ``comparison``).
  """
  kind = experiment_kind(node)
  cfg = to_dataclass(SCHEMAS[kind], node, "")
  return VALIDATORS[kind](cfg)


def to_yaml(cfg: Any) -> str:
  """YAML text of a config dataclass (every field, resolved)."""
  data = dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else plain(cfg, "")
  return OmegaConf.to_yaml(OmegaConf.create(data))


def compose(overrides: Sequence[str] = (), *, config_name: str = "config",
            config_dir: str | pathlib.Path | None = None) -> DictConfig:
  """Compose the Hydra config (without running an app), e.g. in a notebook or a test.

  Raises:
    ConfigError: with Hydra's message for a bad override or a missing config.
  """
  from hydra import compose as hydra_compose
  from hydra import initialize_config_dir
  from hydra.errors import HydraException

  directory = pathlib.Path(config_dir) if config_dir is not None else CONFIG_DIR
  if not directory.is_dir():
    raise ConfigError(f"config directory not found: {directory}")
  try:
    with initialize_config_dir(config_dir=str(directory.resolve()), version_base="1.3"):
      return hydra_compose(config_name=config_name, overrides=list(overrides))
  except (HydraException, OmegaConfBaseException) as e:
    cause = f"\n{e.__cause__}" if isinstance(e.__cause__, OmegaConfBaseException) else ""
    raise ConfigError(f"{e}{cause}") from None


def load_config(overrides: Sequence[str] = (), *, config_dir: str | pathlib.Path | None = None
                ) -> RunConfig:
  """Compose ``configs/`` with Hydra overrides and validate it (``experiment=mae`` gives
  an :class:`MAERunConfig`, ``experiment=demo`` a :class:`DemoConfig`, the default a
  :class:`ComparisonRunConfig`)."""
  return parse_config(compose(overrides, config_dir=config_dir))


def load_run_config(run_dir: str | pathlib.Path) -> RunConfig:
  """The config a run directory was made with (its ``config.yaml``)."""
  path = pathlib.Path(run_dir) / "config.yaml"
  if not path.is_file():
    raise ConfigError(f"{path}: not found")
  return parse_config(OmegaConf.load(path))
