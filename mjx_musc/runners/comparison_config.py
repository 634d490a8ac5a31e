"""The comparison experiment's config (``configs/experiment/comparison.yaml``) and its range
checks, beside its runner :mod:`mjx_musc.runners.comparison` (a sibling module: the runner
and its config together would pass 800 lines).

The sub-configs of the protocol (:class:`MotionConfig`, :class:`TeachingConfig`,
:class:`CtrlSolveConfig`, :class:`OracleConfig`, :class:`DemonstrationsConfig`) are here
for now; they belong beside :mod:`mjx_musc.protocol.teaching`, ``oracle`` and
``demonstrations``. :class:`ComparisonMAEConfig` and :func:`check_mae_source` (where the
body model comes from) are shared with the sweep and the task experiments.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Literal, Protocol

from mjx_musc.errors import ConfigError
from mjx_musc.model.mae import MAEConfig
from mjx_musc.protocol.compensation import get_methods
from mjx_musc.runners.lifecycle import RunConfigBase, check_common
from mjx_musc.runners.mae import MAEDataConfig, check_mae_data
from mjx_musc.schema import check_nonneg, check_pair, check_positive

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
class ComparisonRunConfig(RunConfigBase):
  """Top-level config of the comparison run (``mjx-musc``, the main job)."""

  experiment: ComparisonExperimentConfig = dataclasses.field(
      default_factory=ComparisonExperimentConfig)



class BodyModelExperiment(Protocol):
  """The keys of an experiment with a robot's body model (comparison, sweep, wiping,
  drawing) that :func:`check_mae_source` and :func:`mjx_musc.runners.comparison.body_model_for`
  read."""

  @property
  def body_model(self) -> str: ...

  @property
  def seed(self) -> int: ...

  @property
  def ctrl(self) -> CtrlSolveConfig: ...

  @property
  def mae(self) -> ComparisonMAEConfig: ...


def check_teaching(t: TeachingConfig, where: str) -> None:
  """Range checks of the teacher's pushes."""
  check_nonneg(f"{where}.max_force", t.max_force)
  check_positive(f"{where}.n_pushes", t.n_pushes)
  check_nonneg(f"{where}.push_bandwidth", t.push_bandwidth)
  check_pair(f"{where}.push_duration", t.push_duration, strict_low=True)


def check_ctrl_solve(c: CtrlSolveConfig, where: str) -> None:
  """Range checks of CTRL's tension solve."""
  check_nonneg(f"{where}.f_min", c.f_min)
  check_positive(f"{where}.iterations", c.iterations)
  check_nonneg(f"{where}.reg", c.reg)


def check_oracle(o: OracleConfig, where: str, n_teachings: int) -> None:
  """Range checks of the ORACLE (when enabled), ``n_teachings``: the run's."""
  if not o.enabled:
    return
  if int(o.n_teachings) != o.n_teachings or not 1 <= o.n_teachings <= n_teachings:
    raise ConfigError(f"{where}.n_teachings must be an integer in [1, "
                      f"n_teachings={n_teachings}], got {o.n_teachings}")
  check_positive(f"{where}.steps", o.steps)
  check_positive(f"{where}.learning_rate_mm", o.learning_rate_mm)
  check_positive(f"{where}.batch_size", o.batch_size)


def check_demonstrations(d: DemonstrationsConfig, where: str, n_teachings: int) -> None:
  """Range checks of the multi-demonstration stage (when enabled)."""
  if not d.enabled:
    return
  if int(d.n_corrections) != d.n_corrections or not 1 <= d.n_corrections <= n_teachings:
    raise ConfigError(f"{where}.n_corrections must be an integer in [1, "
                      f"n_teachings={n_teachings}], got {d.n_corrections}")
  if (not d.counts or any(int(c) != c or c < 1 for c in d.counts)
      or list(d.counts) != sorted(set(d.counts))):
    raise ConfigError(f"{where}.counts must be increasing positive "
                      f"integers, got {d.counts}")
  try:
    get_methods(d.methods)
  except ConfigError as err:
    raise ConfigError(f"{where}.methods: {err}") from None
  for key in ("force_jitter", "direction_jitter_deg", "timing_jitter"):
    check_nonneg(f"{where}.{key}", getattr(d, key))


def check_mae_source(e: BodyModelExperiment) -> None:
  """``experiment.body_model`` and, for ``mae``, a checkpoint that exists or the data to
  train one."""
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
      check_mae_data(e.mae.data, "experiment.mae.data")


def validate_comparison(cfg: ComparisonRunConfig) -> ComparisonRunConfig:
  """Range checks of the comparison config that need no model; returns ``cfg``.

  The checkpoint directory must exist (``experiment.mae.checkpoint``); muscle names and
  the waypoints' length are checked against the body when it loads.

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  if int(e.n_teachings) != e.n_teachings or e.n_teachings <= 0:
    raise ConfigError(f"experiment.n_teachings must be a positive integer, got {e.n_teachings}")
  check_positive("experiment.batch_size", e.batch_size)
  if e.time_chunk is not None:
    check_positive("experiment.time_chunk", e.time_chunk)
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
  check_positive("experiment.motion.duration", e.motion.duration)
  check_teaching(e.teaching, "experiment.teaching")
  check_ctrl_solve(e.ctrl, "experiment.ctrl")
  check_oracle(e.oracle, "experiment.oracle", e.n_teachings)
  check_demonstrations(e.demonstrations, "experiment.demonstrations", e.n_teachings)
  check_mae_source(e)
  return cfg
