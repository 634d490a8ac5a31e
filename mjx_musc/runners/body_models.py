"""The robot's body model of a run: exact, an MAE loaded from ``experiment.mae.checkpoint``,
or an MAE trained in the run — what the comparison, the sweep and the task experiments
share (:func:`body_model_for`), with its config groups (``experiment.mae``,
``experiment.ctrl``) and their checks. ``experiment.ctrl`` is
:class:`~mjx_musc.model.body_model.CtrlSolveConfig`, beside the tension solve it configures;
``experiment.mae.data`` is :class:`~mjx_musc.model.datasets.MAEDataConfig`, beside the
collection.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any, Protocol

from mjx_musc.errors import ConfigError
from mjx_musc.model import body_model, mae
from mjx_musc.model.body_model import BodyModel, CtrlSolveConfig
from mjx_musc.model.datasets import MAEDataConfig, check_mae_data
from mjx_musc.model.mae import MAEConfig
from mjx_musc.runners.lifecycle import RunDirConfig, StartedRun
from mjx_musc.runners.mae import train_body_model
from mjx_musc.runs import RunDir
from mjx_musc.sim.body import Body
from mjx_musc.sim.params import ControllerConfig, SimParams

# --------------------------------------------------------------------------- config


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


class BodyModelExperiment(Protocol):
  """The keys of an experiment with a robot's body model (comparison, sweep, wiping,
  drawing) that :func:`check_mae_source` and :func:`body_model_for` read."""

  @property
  def body_model(self) -> str: ...

  @property
  def seed(self) -> int: ...

  @property
  def ctrl(self) -> CtrlSolveConfig: ...

  @property
  def mae(self) -> ComparisonMAEConfig: ...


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
      mae.check_mae_config(e.mae.network, "experiment.mae.network")


# ------------------------------------------------------------------- the body model


def body_model_label(exp: BodyModelExperiment) -> str:
  """What the robot's body model is, for tables that put several side by side (the
  ``body_model`` column of a sweep): ``exact``, ``mae: checkpoint <path>`` or the MAE
  trained in the run with its training pushes, e.g. ``mae: pushes <= 160 N`` or
  ``mae: no pushes`` (``experiment.mae.data.no_force_fraction = 1``), with ``, history k``
  for a history MAE and ``, directions > ε m`` for one with a direction memory."""
  if exp.body_model == "exact":
    return "exact"
  if exp.mae.checkpoint is not None:
    return f"mae: checkpoint {exp.mae.checkpoint}"
  d = exp.mae.data
  k, eps = exp.mae.network.history, exp.mae.network.direction_memory
  # A history MAE (mae.history) or one with a direction memory is another model.
  history = (f", history {k}" if k else "") + (f", directions > {eps:g} m" if eps else "")
  if d.no_force_fraction >= 1 or d.max_force == 0:
    return f"mae: no pushes{history}"
  return f"mae: pushes <= {d.max_force:g} N{history}"


def trains_mae(exp: BodyModelExperiment) -> bool:
  """Whether the run trains its MAE (stages :data:`mjx_musc.runners.mae.TRAIN_STAGES`):
  ``body_model=mae`` without ``mae.checkpoint``."""
  return exp.body_model == "mae" and exp.mae.checkpoint is None


class BodyModelRunConfig(Protocol):
  """The run configs :func:`body_model_for` serves: comparison, sweep, wiping, drawing."""

  @property
  def experiment(self) -> BodyModelExperiment: ...

  @property
  def controller(self) -> ControllerConfig: ...

  @property
  def run(self) -> RunDirConfig: ...


class BodyModelSetup(Protocol):
  """What :func:`body_model_for` reads of a run's setup
  (:class:`mjx_musc.runners.comparison.Setup`, :class:`mjx_musc.protocol.tasks.TaskSetup`)."""

  @property
  def body(self) -> Body: ...

  @property
  def params(self) -> SimParams: ...

  @property
  def nominal(self) -> SimParams: ...

  @property
  def loaded(self) -> mae.MAEModel | None: ...


def body_model_for(run: RunDir, started: StartedRun[Any], setup: BodyModelSetup,
                   metrics: dict[str, Any]) -> BodyModel:
  """The robot's body model: exact, the loaded MAE, or an MAE trained in this run (on
  the config's simulated hardware; stages collect/train/evaluate when
  :func:`trains_mae`).

  Args:
    run: the run directory (the trained MAE's data and ``checkpoint/``).
    started: the run (its config is a :class:`BodyModelRunConfig`; its progress and
      rollout backend).
    setup: the body, the simulated hardware, the nominal parameters, a loaded MAE.
    metrics: the run's metrics; gets ``mae``.
  """
  cfg: BodyModelRunConfig = started.cfg
  exp = cfg.experiment
  c = exp.ctrl
  if exp.body_model == "exact":
    return body_model.exact_body_model(setup.body, setup.nominal, f_min=c.f_min, reg=c.reg,
                                     iterations=c.iterations)
  loaded = setup.loaded
  if loaded is None:
    loaded, trained, _ = train_body_model(run, setup.body, setup.params, exp.mae.data,
                                          exp.mae.network, cfg.controller, seed=exp.seed,
                                          progress=started.progress,
                                          physics_check=cfg.run.physics_check,
                                          save_failed=lambda m: run.write_json(
                                              "metrics.json", {**metrics, "mae": m}),
                                          backend=started.backend)
    metrics["mae"] = {"checkpoint": str(run.file("checkpoint")), **trained}
  else:
    metrics["mae"] = {"checkpoint": str(exp.mae.checkpoint)}
  return mae.mae_body_model(loaded, setup.body, setup.nominal, f_min=c.f_min, reg=c.reg,
                                 iterations=c.iterations)
