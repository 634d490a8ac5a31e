"""The experiment kinds, and composing, converting and checking their Hydra configs.

One table, :data:`EXPERIMENTS`, maps ``experiment.kind`` to its schema (the top-level
``<Kind>RunConfig``), its validator (``validate_<kind>``) and its runner (``run_<kind>``);
each lives beside its runner (:mod:`~mjx_musc.runners.demo`, :mod:`~mjx_musc.runners.mae`,
:mod:`~mjx_musc.runners.comparison`,
:mod:`~mjx_musc.runners.sweep`, :mod:`~mjx_musc.runners.tasks`,
:mod:`~mjx_musc.runners.learn_compensation`). The CLI
(:mod:`mjx_musc.cli`), ``experiments/*.py``, ``notebooks/make_small_results.py`` and the
tests all go through it; another experiment is added with :func:`register_experiment`.

Hydra composes ``configs/`` (groups ``body``, ``controller``, ``realism``,
``experiment``, ``body_model``) into a plain ``DictConfig``; :func:`parse_config` then
converts it into the kind's dataclass with :func:`mjx_musc.schema.to_dataclass`, which
rejects unknown keys (suggesting the closest valid one) and wrong types, naming the full
dotted key, and runs the kind's range checks. Checks that need the MJCF (muscle names,
sites) happen when the body loads (:func:`mjx_musc.sim.body.load_body`).

The schemas are validated after composition rather than registered with Hydra's
``ConfigStore``: the messages are ours (with suggestions), and the YAML files stay the
single place users read the defaults (``tests/test_config.py`` checks that the YAML and
the dataclass defaults agree).

From a notebook::

  from mjx_musc.runners.registry import load_config, run_experiment
  cfg = load_config(["experiment=demo", "experiment.n_scenarios=4", "realism=off"])
  run_dir = run_experiment(cfg)
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from mjx_musc import runtime
from mjx_musc.errors import ConfigError
from mjx_musc.runners import comparison, demo, learn_compensation, mae, sweep, tasks
from mjx_musc.runners.lifecycle import RunConfig
from mjx_musc.schema import is_union, plain, suggest, to_dataclass


def _config_dir() -> pathlib.Path:
  checkout = pathlib.Path(__file__).resolve().parents[2] / "configs"
  packaged = pathlib.Path(__file__).resolve().parents[1] / "conf"  # a wheel, if it ships them
  return checkout if checkout.is_dir() or not packaged.is_dir() else packaged


#: Hydra config directory: ``configs/`` of the repository checkout (editable install).
CONFIG_DIR = _config_dir()
#: The kind of a config that names none (the main job).
DEFAULT_KIND = "comparison"


@dataclasses.dataclass(frozen=True)
class Experiment:
  """One experiment kind.

  Attributes:
    kind: ``experiment.kind``.
    schema: its top-level config dataclass (``<Kind>RunConfig``).
    validate: its range checks, ``cfg → cfg`` (raise :class:`ConfigError` naming the key).
    run: its runner, ``run(cfg, *, overrides=None, verbose=True) → run directory``.
  """

  kind: str
  schema: type
  validate: Callable[[Any], Any]
  run: Callable[..., pathlib.Path]


#: ``experiment.kind`` → its :class:`Experiment` (filled by :func:`register_experiment`).
EXPERIMENTS: dict[str, Experiment] = {}


def register_experiment(kind: str, *, schema: type, validate: Callable[[Any], Any],
                        run: Callable[..., pathlib.Path]) -> Experiment:
  """Add (or replace) the experiment ``kind``: ``mjx-musc experiment.kind=<kind>`` (or an
  ``experiment=<option>`` whose YAML sets it) then converts with ``schema``, checks with
  ``validate`` and runs ``run``."""
  EXPERIMENTS[kind] = entry = Experiment(kind=kind, schema=schema, validate=validate, run=run)
  return entry


register_experiment("demo", schema=demo.DemoConfig, validate=demo.validate_demo,
                    run=demo.run_demo)
register_experiment("mae", schema=mae.MAERunConfig, validate=mae.validate_mae, run=mae.run_mae)
register_experiment("comparison", schema=comparison.ComparisonRunConfig,
                    validate=comparison.validate_comparison, run=comparison.run_comparison)
register_experiment("sweep", schema=sweep.SweepRunConfig, validate=sweep.validate_sweep,
                    run=sweep.run_sweep)
register_experiment("learn_compensation",
                    schema=learn_compensation.LearnCompensationRunConfig,
                    validate=learn_compensation.validate_learn_compensation,
                    run=learn_compensation.run_learn_compensation)
for _kind in ("wiping", "drawing"):
  register_experiment(_kind, schema=tasks.TaskRunConfig, validate=tasks.validate_task,
                      run=tasks.run_task)


def experiment(kind: str) -> Experiment:
  """The registered experiment ``kind``.

  Raises:
    ConfigError: for an unknown kind, with the closest known one.
  """
  if kind not in EXPERIMENTS:
    raise ConfigError(f"experiment.kind: must be one of {list(EXPERIMENTS)}, got {kind!r}"
                      f"{suggest(str(kind), list(EXPERIMENTS))}")
  return EXPERIMENTS[kind]


def experiment_kind(node: Any) -> str:
  """``experiment.kind`` of a config node (dict, OmegaConf or dataclass; default
  :data:`DEFAULT_KIND`, the main job).

  Raises:
    ConfigError: for an unknown kind.
  """
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    return experiment(node.experiment.kind).kind
  node = plain(node, "") if node is not None else {}
  exp = node.get("experiment", {}) if isinstance(node, Mapping) else {}
  kind = exp.get("kind", DEFAULT_KIND) if isinstance(exp, Mapping) else DEFAULT_KIND
  return experiment(kind).kind


def parse_config(node: Any) -> RunConfig:
  """A validated run config from a composed Hydra config, dict or dataclass, its schema
  chosen by ``experiment.kind`` (:data:`EXPERIMENTS`; default ``comparison``).

  Raises:
    ConfigError: one line naming the key.
  """
  entry = experiment(experiment_kind(node))
  return entry.validate(to_dataclass(entry.schema, node, ""))


def run_experiment(cfg: Any, *, overrides: Sequence[str] | None = None,
                   verbose: bool = True) -> pathlib.Path:
  """Run a config (a dataclass, dict or composed Hydra config) with the runner of its
  ``experiment.kind``; what ``mjx-musc`` does after composing.

  Returns:
    The run directory.
  """
  try:
    return experiment(experiment_kind(cfg)).run(cfg, overrides=overrides, verbose=verbose)
  finally:
    runtime.release_host_memory()  # runs one after another stay flat (its docstring)


# ------------------------------------------------------------------ Hydra composition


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
  an :class:`~mjx_musc.runners.mae.MAERunConfig`, ``experiment=demo`` a
  :class:`~mjx_musc.runners.demo.DemoConfig`, the default a
  :class:`~mjx_musc.runners.comparison.ComparisonRunConfig`).

  Raises:
    ConfigError: one line naming the key: an unknown key or group option
      (:func:`check_override_keys`, with ``configs/``), a bad value, or Hydra's message.
  """
  if config_dir is None:
    check_override_keys(overrides)
  return parse_config(compose(overrides, config_dir=config_dir))


def load_run_config(run_dir: str | pathlib.Path) -> RunConfig:
  """The validated config a run directory was made with (its ``config.yaml``; the report
  layer's :func:`mjx_musc.report.analysis.load_run_config` reads the same file as an
  OmegaConf node)."""
  path = pathlib.Path(run_dir) / "config.yaml"
  if not path.is_file():
    raise ConfigError(f"{path}: not found")
  return parse_config(OmegaConf.load(path))


# ------------------------------------------------------- command-line override keys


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
    cls = EXPERIMENTS[kind or DEFAULT_KIND].schema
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
    return DEFAULT_KIND
  for item in defaults:
    if isinstance(item, Mapping) and "experiment" in item:
      return str(item["experiment"])
  return DEFAULT_KIND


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
  return kind if kind in EXPERIMENTS else None
