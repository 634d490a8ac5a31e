"""The run lifecycle every runner shares, and the config groups every run has.

A runner (``run_demo``, ``run_mae``, ``run_comparison``, ``run_sweep``, ``run_task``)
declares its schema, its validator, its stages and its banner, and :func:`start_run` does
the rest of the start, the same way for every kind::

  started = start_run(cfg, schema=DemoConfig, validate=validate_demo, stages=demo_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started                            # run.resume=true: this run is complete
  with started.progress.stage("load", "loading body and parameters"):
    ...                                       # checks that need the model: no directory yet
  with started.run_dir() as run:              # config.yaml, versions.json, seed, overrides
    ...                                       # COMPLETE last, or FAILED

:func:`start_run`, in this order: converts and validates the config (one line naming the
key on error, before anything is written), skips a complete identical run
(``run.resume``), sets the process-wide settings (:func:`mjx_musc.runtime.configure`:
matmul precision, ``run.jax_cache_dir``), makes the :class:`Progress` of the runner's
stage list (its ``[i/n]`` total is the list's length, and a stage entered out of that list
is a bug that fails loudly), resolves the rollout backend and prints the banner.
:meth:`StartedRun.run_dir` then makes the run directory (:class:`mjx_musc.runs.RunDir`),
prints it and writes the metadata; :meth:`StartedRun.write_metrics` writes the final
``metrics.json`` with the stage times.
"""

from __future__ import annotations

import contextlib
import dataclasses
import pathlib
import re
import sys
import time
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Generic, Protocol, TypeVar

import jax

from mjx_musc import runtime
from mjx_musc.errors import ConfigError
from mjx_musc.runs import RunDir, completed_run
from mjx_musc.schema import check_positive, plain, to_dataclass, to_yaml
from mjx_musc.sim import rollouts
from mjx_musc.sim.body import BodyConfig
from mjx_musc.sim.params import BACKEND_CHOICES, ControllerConfig, RealismConfig

# ------------------------------------------------------------------ the shared groups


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
class RunConfigBase:
  """The groups every run config has; each kind's ``<Kind>RunConfig`` adds its
  ``experiment``."""

  body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
  controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
  realism: RealismConfig = dataclasses.field(default_factory=RealismConfig)
  run: RunDirConfig = dataclasses.field(default_factory=RunDirConfig)
  #: The engine of every forward rollout (:mod:`mjx_musc.sim.rollouts`): ``mjx``, ``c`` (C
  #: MuJoCo on every CPU core) or ``auto`` (``c`` where JAX runs on the CPU, else ``mjx``).
  backend: str = "auto"


class ExperimentConfig(Protocol):
  """What every kind's ``experiment`` group has (``<Kind>ExperimentConfig``)."""

  @property
  def kind(self) -> str: ...

  @property
  def name(self) -> str: ...

  @property
  def seed(self) -> int: ...


class RunConfig(Protocol):
  """A run config of any kind (a :class:`RunConfigBase` with its ``experiment``)."""

  @property
  def experiment(self) -> ExperimentConfig: ...

  @property
  def body(self) -> BodyConfig: ...

  @property
  def controller(self) -> ControllerConfig: ...

  @property
  def realism(self) -> RealismConfig: ...

  @property
  def run(self) -> RunDirConfig: ...

  @property
  def backend(self) -> str: ...


C = TypeVar("C", bound=RunConfig)


def check_common(cfg: RunConfig) -> None:
  """The checks of the groups every run has (``experiment.name``, ``seed``, the periods,
  ``run``, ``backend``); each ``validate_<kind>`` calls it first.

  Raises:
    ConfigError: naming the field.
  """
  e = cfg.experiment
  if not re.fullmatch(r"[A-Za-z0-9_.\-]+", e.name) or e.name in (".", ".."):
    raise ConfigError(f"experiment.name must be a plain directory name "
                      f"(letters, digits, '_', '-', '.'), got {e.name!r}")
  if not 0 <= e.seed < 2**32:
    raise ConfigError(f"experiment.seed must be in [0, 2**32), got {e.seed}")
  check_positive("controller.control_period", cfg.controller.control_period)
  check_positive("controller.keyframe_period", cfg.controller.keyframe_period)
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


def schema_kinds(schema: type) -> tuple[str, ...]:
  """The ``experiment.kind`` values a run schema accepts (its ``Literal``), its default
  first."""
  exp_cls = typing.get_type_hints(schema)["experiment"]
  kinds = typing.get_args(typing.get_type_hints(exp_cls)["kind"])
  default = next(f.default for f in dataclasses.fields(exp_cls) if f.name == "kind")
  return (default,) + tuple(k for k in kinds if k != default)


def parse_run_config(node: Any, schema: type[C], validate: Callable[[C], C]) -> C:
  """``node`` (a ``schema`` instance, a dict or a composed Hydra config) converted into
  ``schema`` and validated; an absent ``experiment.kind`` is the schema's default.

  Raises:
    ConfigError: naming the key (an unknown or mistyped key, a value out of range, or a
      kind that this schema's runner does not run).
  """
  kinds = schema_kinds(schema)
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    kind = getattr(getattr(node, "experiment", None), "kind", kinds[0])
  else:
    data = plain(node, "") if node is not None else {}
    exp = data.get("experiment", {}) if isinstance(data, Mapping) else {}
    kind = exp.get("kind", kinds[0]) if isinstance(exp, Mapping) else kinds[0]
  if kind not in kinds:
    raise ConfigError(f"experiment.kind: {schema.__name__} is the config of "
                      f"experiment.kind={' or '.join(kinds)}, got {kind!r} "
                      "(mjx_musc.runners.registry.run_experiment picks the runner by kind)")
  if isinstance(node, schema):
    return validate(node)
  return validate(to_dataclass(schema, node, ""))


# ------------------------------------------------------------------------- progress


@dataclasses.dataclass
class Stage:
  """A running stage: set ``note`` to print it after the stage's time."""

  note: str = ""
  seconds: float = 0.0


class Progress:
  """Prints ``[i/n] title ... 1.2 s (note)`` per stage and keeps the timings.

  Args:
    stages: the keys of the stages in the order they run (``n`` is their number); a
      stage entered out of this order raises :class:`RuntimeError` (the runner's stage
      list is out of date). An ``int`` gives ``n`` without keys to check.
    verbose: print (the timings are kept either way).
    stream: where to print (default ``sys.stdout``).
  """

  def __init__(self, stages: Sequence[str] | int, verbose: bool = True, stream: Any = None):
    self.stages: tuple[str, ...] | None = None if isinstance(stages, int) else tuple(stages)
    self.total = stages if isinstance(stages, int) else len(self.stages)
    self.verbose, self.index = verbose, 0
    self.stream = stream
    self.seconds: dict[str, float] = {}
    self._open = False  # a stage's line waits for its time

  def say(self, text: str) -> None:
    """Print a line (below the title of a stage that is running)."""
    if self.verbose:
      out = self.stream or sys.stdout
      if self._open:  # a line said inside a stage goes below the stage's title
        print(file=out)
        self._open = False
      print(text, file=out, flush=True)

  @contextlib.contextmanager
  def stage(self, key: str, title: str) -> Iterator[Stage]:
    """Time the stage ``key`` (its seconds kept in :attr:`seconds`), printing ``title``."""
    if self.stages is not None:
      expected = self.stages[self.index] if self.index < len(self.stages) else None
      if key != expected:
        raise RuntimeError(f"stage {key!r} entered where the stage list {list(self.stages)} "
                           f"has {expected!r} next: the runner's stage list is out of date")
    self.index += 1
    out = self.stream or sys.stdout
    if self.verbose:
      print(f"[{self.index}/{self.total}] {title} ...", end="", file=out, flush=True)
      self._open = True
    st = Stage()
    t0 = time.perf_counter()
    try:
      yield st
    except BaseException:
      if self.verbose:
        print(" failed" if self._open else f"      [{self.index}/{self.total}] failed",
              file=out, flush=True)
        self._open = False
      raise
    st.seconds = time.perf_counter() - t0
    self.seconds[key] = st.seconds
    if self.verbose:
      lead = "" if self._open else f"      [{self.index}/{self.total}] done in"
      print(f"{lead} {st.seconds:.1f} s" + (f"  ({st.note})" if st.note else ""), file=out,
            flush=True)
      self._open = False


# ------------------------------------------------------------------------ the start


@dataclasses.dataclass
class StartedRun(Generic[C]):
  """A run that :func:`start_run` started: validated, not complete, banner printed.

  Attributes:
    cfg: the validated config.
    progress: its stages' progress (the total from the runner's stage list).
    backend: the resolved engine of the forward rollouts (``mjx`` or ``c``).
    platform: JAX's default backend (``cpu``, ``gpu``).
    device: the first device's kind.
    overrides: the command-line overrides (``overrides.yaml``).
    t_start: :func:`time.perf_counter` when the run started.
  """

  cfg: C
  progress: Progress
  backend: str
  platform: str
  device: str
  overrides: Sequence[str] | None
  t_start: float

  def elapsed(self) -> float:
    """Seconds since the run started."""
    return time.perf_counter() - self.t_start

  @contextlib.contextmanager
  def run_dir(self) -> Iterator[RunDir]:
    """Make the run directory (``run.dir`` or a fresh one), print it, write
    ``config.yaml``, ``versions.json``, ``seed`` and ``overrides.yaml``; on leaving,
    ``COMPLETE`` (or ``FAILED`` with the error, which is re-raised)."""
    exp = self.cfg.experiment
    run = RunDir.create(self.cfg.run.dir, root=self.cfg.run.root, experiment=exp.name,
                        resume=self.cfg.run.resume)
    self.progress.say(f"      run directory: {run.path}")
    with run:
      run.write_metadata(to_yaml(self.cfg), exp.seed, self.overrides)
      yield run

  def write_metrics(self, run: RunDir, metrics: dict[str, Any]) -> None:
    """Add the stage times (``stage_s``) and the run's time (``total_s``) to ``metrics``
    and write them as ``metrics.json``."""
    if self.backend == "c":
      metrics.setdefault("rollout_law", rollouts.c_law()[0])
    metrics["stage_s"] = dict(self.progress.seconds)
    metrics["total_s"] = self.elapsed()
    run.write_json("metrics.json", metrics)


def start_run(cfg: C | Mapping[str, Any], *, schema: type[C],
              validate: Callable[[C], C], stages: Callable[[C], Sequence[str]],
              banner: Callable[[C, str], str], overrides: Sequence[str] | None = None,
              verbose: bool = True) -> StartedRun[C] | pathlib.Path:
  """Start a run of one experiment kind (module docstring).

  Args:
    cfg: a ``schema`` instance, or a dict / composed Hydra config converted into it.
    schema: the kind's run config (``<Kind>RunConfig``).
    validate: its range checks (``validate_<kind>``).
    stages: the keys of the stages this config runs, in order (the ``[i/n]`` total).
    banner: the first line, from the config and ``"<platform> (<device>), <backend>
      rollouts"``.
    overrides: the command-line overrides, recorded in ``overrides.yaml``.
    verbose: print the banner and the progress.

  Returns:
    The :class:`StartedRun`, or the run directory of this same run found complete there
    (``run.resume=true``: :func:`mjx_musc.runs.completed_run`), which the runner returns.

  Raises:
    ConfigError: a bad config (nothing is written), or a different run complete in
      ``run.dir``.
  """
  t_start = time.perf_counter()
  cfg = parse_run_config(cfg, schema, validate)
  if done := completed_run(cfg.run.dir, to_yaml(cfg), resume=cfg.run.resume, verbose=verbose):
    return done  # run.resume=true and this run is complete already
  runtime.configure(jax_cache_dir=cfg.run.jax_cache_dir)
  progress = Progress(stages(cfg), verbose)
  backend = rollouts.resolve_backend(cfg.backend)
  started = StartedRun(cfg=cfg, progress=progress, backend=backend,
                       platform=jax.default_backend(), device=jax.devices()[0].device_kind,
                       overrides=overrides, t_start=t_start)
  rollout = f"{backend} rollouts"
  if backend == "c":
    law, why = rollouts.c_law()
    rollout += " (muscle law compiled)" if law == "compiled" else f" (muscle law in NumPy: {why})"
  progress.say(banner(cfg, f"{started.platform} ({started.device}), {rollout}"))
  return started
