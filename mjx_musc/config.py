"""Config schemas of runs and their strict conversion from YAML/Hydra/OmegaConf nodes.

Hydra composes ``configs/`` (groups ``body``, ``controller``, ``realism``,
``experiment``) into a plain ``DictConfig``; :func:`parse_config` then converts it into
the frozen-shape dataclass :class:`DemoConfig` with :func:`to_dataclass`, which rejects
unknown keys (suggesting the closest valid one) and wrong types, naming the full dotted
key. Range checks that need no model (``experiment.n_scenarios > 0`` …) are in
:func:`validate_demo`; checks that need the MJCF (muscle names, sites) happen when the
body loads (:func:`mjx_musc.body.load_body`).

The schema is validated manually after composition rather than registered with Hydra's
``ConfigStore``: the messages are ours (with suggestions), and the YAML files stay the
single place users read the defaults (``tests/test_config.py`` checks that the YAML and
the dataclass defaults agree).

From a notebook::

  from mjx_musc.config import load_config
  cfg = load_config(["experiment.n_scenarios=4", "realism=off"])
"""

from __future__ import annotations

import dataclasses
import difflib
import pathlib
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from mjx_musc.body import BodyConfig
from mjx_musc.errors import ConfigError
from mjx_musc.params import ControllerConfig, RealismConfig

T = TypeVar("T")

def _config_dir() -> pathlib.Path:
  checkout = pathlib.Path(__file__).resolve().parents[1] / "configs"
  packaged = pathlib.Path(__file__).resolve().parent / "conf"  # a wheel, if it ships them
  return checkout if checkout.is_dir() or not packaged.is_dir() else packaged


#: Hydra config directory: ``configs/`` of the repository checkout (editable install).
CONFIG_DIR = _config_dir()


@dataclasses.dataclass
class DemoExperimentConfig:
  """The simulation demo: random reachable postures held under random smooth pushes.

  Attributes:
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
  """

  dir: str | None = None
  root: str = "runs"
  jax_cache_dir: str | None = None


@dataclasses.dataclass
class DemoConfig:
  """Top-level config of the demo run (``mjx-musc``)."""

  body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
  controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
  realism: RealismConfig = dataclasses.field(default_factory=RealismConfig)
  experiment: DemoExperimentConfig = dataclasses.field(default_factory=DemoExperimentConfig)
  run: RunDirConfig = dataclasses.field(default_factory=RunDirConfig)


RunConfig = DemoConfig  # the only run kind so far


def _join(prefix: str, key: Any) -> str:
  return f"{prefix}.{key}" if prefix else str(key)


def _suggest(name: str, options: Sequence[str]) -> str:
  close = difflib.get_close_matches(str(name), list(options), n=3, cutoff=0.6)
  return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _type_name(tp: Any) -> str:
  if tp is type(None):
    return "null"
  if isinstance(tp, type) and not typing.get_args(tp):
    return tp.__name__
  return str(tp).replace("typing.", "")


def _is_union(tp: Any) -> bool:
  return typing.get_origin(tp) in (typing.Union, types.UnionType)


def _plain(node: Any, where: str) -> Any:
  """OmegaConf containers → resolved Python containers (errors name the key)."""
  if isinstance(node, (DictConfig, ListConfig)):
    try:
      return OmegaConf.to_container(node, resolve=True, throw_on_missing=True)
    except OmegaConfBaseException as e:
      key = getattr(e, "full_key", None) or where or "config"
      msg = str(e).splitlines()[0] if str(e) else type(e).__name__
      raise ConfigError(f"{key}: {msg}") from None
  return node


def _convert(tp: Any, value: Any, where: str) -> Any:
  """Check ``value`` against the type hint ``tp`` and convert it (lists, dicts, nesting)."""
  value = _plain(value, where)
  if tp is Any:
    return value
  if _is_union(tp):
    args = typing.get_args(tp)
    if value is None:
      if type(None) in args:
        return None
      raise ConfigError(f"{where}: must not be null (expected {_type_name(tp)})")
    options = [a for a in args if a is not type(None)]
    errors = []
    for option in options:
      try:
        return _convert(option, value, where)
      except ConfigError as e:
        errors.append(e)
    if len(options) == 1:
      raise errors[0]
    raise ConfigError(f"{where}: expected {_type_name(tp)}, got "
                      f"{type(value).__name__} {value!r}")
  if value is None:
    raise ConfigError(f"{where}: must not be null (expected {_type_name(tp)})")
  if dataclasses.is_dataclass(tp):
    return to_dataclass(tp, value, where)
  origin, args = typing.get_origin(tp), typing.get_args(tp)
  if origin is typing.Literal:
    if value not in args:
      raise ConfigError(f"{where}: must be one of {list(args)}, got {value!r}"
                        f"{_suggest(str(value), [str(a) for a in args])}")
    return value
  if origin in (list, Sequence, tuple):
    if not isinstance(value, (list, tuple)):
      raise ConfigError(f"{where}: expected a list ({_type_name(tp)}), got "
                        f"{type(value).__name__} {value!r}")
    if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
      if len(value) != len(args):
        raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
      return tuple(_convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    item = args[0] if args else Any
    out = [_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    return tuple(out) if origin is tuple else out
  if origin in (dict, Mapping):
    if not isinstance(value, Mapping):
      raise ConfigError(f"{where}: expected a mapping ({_type_name(tp)}), got "
                        f"{type(value).__name__} {value!r}")
    kt, vt = args if args else (Any, Any)
    return {_convert(kt, k, where): _convert(vt, v, _join(where, k)) for k, v in value.items()}
  if tp is bool:
    if not isinstance(value, bool):
      raise ConfigError(f"{where}: expected a bool (true/false), got "
                        f"{type(value).__name__} {value!r}")
    return value
  if tp is int:
    if isinstance(value, bool) or not isinstance(value, int):
      raise ConfigError(f"{where}: expected an int, got {type(value).__name__} {value!r}")
    return value
  if tp is float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
      raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    return float(value)
  if tp is str:
    if not isinstance(value, str):
      raise ConfigError(f"{where}: expected a string, got {type(value).__name__} {value!r}")
    return value
  if isinstance(tp, type):
    if not isinstance(value, tp):
      raise ConfigError(f"{where}: expected {_type_name(tp)}, got "
                        f"{type(value).__name__} {value!r}")
    return value
  raise ConfigError(f"{where}: unsupported schema type {tp!r}")  # a schema bug


def to_dataclass(cls: type[T], node: Any, prefix: str = "") -> T:
  """Convert a dict / OmegaConf node into the (nested) dataclass ``cls``, strictly.

  Keys missing from ``node`` take the dataclass defaults; interpolations are resolved.

  Args:
    cls: a dataclass type whose fields carry type hints (``int``, ``float``, ``bool``,
      ``str``, ``X | None``, ``list[X]``, ``tuple[X, ...]``, ``dict[str, X]``,
      ``Literal[...]``, nested dataclasses).
    node: a mapping, an OmegaConf ``DictConfig``, an instance of ``cls`` (returned as
      is), or ``None`` (all defaults).
    prefix: dotted key of ``node`` in the whole config, used in messages (``"body"``).

  Returns:
    An instance of ``cls``.

  Raises:
    ConfigError: naming the full dotted key of an unknown key (with the closest valid
      key), a value of the wrong type, or a missing mandatory value.
  """
  if isinstance(node, cls):
    return node
  if node is None:
    node = {}
  node = _plain(node, prefix)
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    node = dataclasses.asdict(node)
  if not isinstance(node, Mapping):
    raise ConfigError(f"{prefix or 'config'}: expected a mapping ({cls.__name__}), got "
                      f"{type(node).__name__} {node!r}")
  fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
  hints = typing.get_type_hints(cls)
  for key in node:
    if key not in fields:
      raise ConfigError(f"{_join(prefix, key)}: unknown key{_suggest(str(key), list(fields))}"
                        f" (valid keys of {prefix or 'the config'}: {', '.join(fields)})")
  kwargs = {name: _convert(hints[name], node[name], _join(prefix, name)) for name in node}
  return cls(**kwargs)


_OVERRIDE_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def check_override_keys(args: Sequence[str], cls: type | None = None) -> None:
  """Check the keys of plain ``key=value`` command-line overrides against the schema.

  Hydra rejects an unknown key too, but without a suggestion; this names the full key
  and the closest valid one. Arguments that are options (``-m``, ``--cfg``), appends
  (``+key=``), deletions (``~key``), ``hydra.*`` keys, config-group choices
  (``body=arm_box``, ``body/...``) and keys inside free-form mappings
  (``body.unit_overrides.*``) are left to Hydra.

  Raises:
    ConfigError: for the first unknown key.
  """
  cls = cls or DemoConfig
  groups = {f.name for f in dataclasses.fields(cls) if dataclasses.is_dataclass(f.type)
            or dataclasses.is_dataclass(typing.get_type_hints(cls).get(f.name))}
  for arg in args:
    if arg.startswith(("-", "+", "~")) or "=" not in arg:
      continue
    key = arg.split("=", 1)[0]
    if not _OVERRIDE_KEY.fullmatch(key) or key.startswith("hydra.") or key == "hydra":
      continue
    parts = key.split(".")
    if len(parts) == 1 and parts[0] in groups:
      continue  # a config-group choice
    tp: Any = cls
    for i, part in enumerate(parts):
      while _is_union(tp):
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
      if not dataclasses.is_dataclass(tp):
        break  # inside a free-form mapping or a scalar: Hydra decides
      hints = typing.get_type_hints(tp)
      names = [f.name for f in dataclasses.fields(tp)]
      if part not in names:
        where = ".".join(parts[: i + 1])
        parent = ".".join(parts[:i]) or "the config"
        raise ConfigError(f"{where}: unknown key{_suggest(part, names)} (valid keys of "
                          f"{parent}: {', '.join(names)})")
      tp = hints[part]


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
  e = cfg.experiment
  if not re.fullmatch(r"[A-Za-z0-9_.\-]+", e.name) or e.name in (".", ".."):
    raise ConfigError(f"experiment.name must be a plain directory name "
                      f"(letters, digits, '_', '-', '.'), got {e.name!r}")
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
  if not 0 <= e.seed < 2**32:
    raise ConfigError(f"experiment.seed must be in [0, 2**32), got {e.seed}")
  _positive("controller.control_period", cfg.controller.control_period)
  _positive("controller.keyframe_period", cfg.controller.keyframe_period)
  if not cfg.run.root:
    raise ConfigError("run.root must not be empty")
  if cfg.run.dir is not None and not cfg.run.dir:
    raise ConfigError("run.dir must be null or a path, got ''")
  return cfg


def parse_config(node: Any) -> DemoConfig:
  """A validated :class:`DemoConfig` from a composed Hydra config, dict or dataclass."""
  return validate_demo(to_dataclass(DemoConfig, node, ""))


def to_yaml(cfg: Any) -> str:
  """YAML text of a config dataclass (every field, resolved)."""
  data = dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else _plain(cfg, "")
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
                ) -> DemoConfig:
  """Compose ``configs/`` with Hydra overrides and validate it into a :class:`DemoConfig`."""
  return parse_config(compose(overrides, config_dir=config_dir))


def load_run_config(run_dir: str | pathlib.Path) -> DemoConfig:
  """The :class:`DemoConfig` a run directory was made with (its ``config.yaml``)."""
  path = pathlib.Path(run_dir) / "config.yaml"
  if not path.is_file():
    raise ConfigError(f"{path}: not found")
  return parse_config(OmegaConf.load(path))
