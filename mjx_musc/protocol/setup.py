"""What the comparison and the task experiments set up the same way before any rollout:
the compensated muscles (a mask over the body's muscles) and a body model loaded from
``experiment.mae.checkpoint``. Both raise config errors naming the key, before a run
directory exists.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from mjx_musc.errors import ConfigError
from mjx_musc.model import mae
from mjx_musc.sim.body import Body


def muscle_mask(body: Body, excluded: Sequence[str]) -> np.ndarray | None:
  """``(n,)`` 1 for compensated muscles, 0 for ``excluded`` ones (``None``: all).

  Raises:
    ConfigError: for an unknown muscle name.
  """
  if not excluded:
    return None
  names = list(body.spec.muscle_names)
  unknown = [m for m in excluded if m not in names]
  if unknown:
    raise ConfigError(f"experiment.excluded_muscles: unknown muscle(s) {unknown}; the body's "
                      f"muscles are {names}")
  return np.asarray([0.0 if m in excluded else 1.0 for m in names], np.float32)


class MAECheckpoint(Protocol):
  """``experiment.mae``'s checkpoint (``null``: trained in the run)."""

  @property
  def checkpoint(self) -> str | None: ...


class BodyModelSource(Protocol):
  """Where an experiment's body model comes from (``experiment.body_model``,
  ``experiment.mae.checkpoint``): the comparison's, the sweep's and the tasks' configs."""

  @property
  def body_model(self) -> str: ...

  @property
  def mae(self) -> MAECheckpoint: ...


def load_checkpoint(exp: BodyModelSource, body: Body) -> mae.MAEModel | None:
  """The MAE of ``experiment.mae.checkpoint`` (``None`` when training or exact), loaded
  before the run directory exists: a checkpoint of another body is a config error."""
  if exp.body_model != "mae" or exp.mae.checkpoint is None:
    return None
  try:
    return mae.load_mae(pathlib.Path(exp.mae.checkpoint).expanduser(),
                        muscle_names=body.spec.muscle_names, joint_names=body.spec.joint_names)
  except ConfigError as e:
    raise ConfigError(f"experiment.mae.checkpoint: {e}") from None
