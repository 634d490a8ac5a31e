"""Strict conversion of YAML / Hydra / OmegaConf nodes into typed dataclass schemas.

The lowest layer of the configs: it imports nothing of the project but its errors, so a
component (the body, the task scenes, the video, a runner) declares its config dataclass
beside its code, with the range checks of that group, and converts a node into it without
importing the experiments' schemas (each in its runner module; the registry of
experiment kinds is :mod:`mjx_musc.runners.registry`). :func:`to_dataclass` rejects unknown
keys (suggesting the closest valid one) and wrong types, naming the full dotted key;
:func:`to_yaml` is its inverse.

Range checks are functions, one style everywhere: ``validate_<kind>(cfg)`` of a whole run
config (in its runner module) calls ``check_<group>(cfg.<group>, where)`` of each group
(beside the group's dataclass) and the cross-group checks; all raise
:class:`~mjx_musc.errors.ConfigError` naming the full dotted key, with the helpers
:func:`check_positive`, :func:`check_nonneg`, :func:`check_count`, :func:`check_pair` and :func:`check_vector`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from mjx_musc.errors import ConfigError

T = TypeVar("T")


def join_key(prefix: str, key: Any) -> str:
  """``prefix.key`` (``key`` alone at the top level)."""
  return f"{prefix}.{key}" if prefix else str(key)


def suggest(name: str, options: Sequence[str]) -> str:
  """``"; did you mean 'x'?"`` for the closest of ``options``, or ``""``."""
  close = difflib.get_close_matches(str(name), list(options), n=3, cutoff=0.6)
  return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def type_name(tp: Any) -> str:
  """A type hint as users read it in messages (``float``, ``list[int]``, ``null``)."""
  if tp is type(None):
    return "null"
  if isinstance(tp, type) and not typing.get_args(tp):
    return tp.__name__
  return str(tp).replace("typing.", "")


def is_union(tp: Any) -> bool:
  """``X | Y`` or ``Optional[X]``."""
  return typing.get_origin(tp) in (typing.Union, types.UnionType)


def plain(node: Any, where: str) -> Any:
  """OmegaConf containers → resolved Python containers (errors name the key)."""
  if isinstance(node, (DictConfig, ListConfig)):
    try:
      return OmegaConf.to_container(node, resolve=True, throw_on_missing=True)
    except OmegaConfBaseException as e:
      key = getattr(e, "full_key", None) or where or "config"
      msg = str(e).splitlines()[0] if str(e) else type(e).__name__
      raise ConfigError(f"{key}: {msg}") from None
  return node


def convert(tp: Any, value: Any, where: str) -> Any:
  """Check ``value`` against the type hint ``tp`` and convert it (lists, dicts, nesting)."""
  value = plain(value, where)
  if tp is Any:
    return value
  if is_union(tp):
    args = typing.get_args(tp)
    if value is None:
      if type(None) in args:
        return None
      raise ConfigError(f"{where}: must not be null (expected {type_name(tp)})")
    options = [a for a in args if a is not type(None)]
    errors = []
    for option in options:
      try:
        return convert(option, value, where)
      except ConfigError as e:
        errors.append(e)
    if len(options) == 1:
      raise errors[0]
    raise ConfigError(f"{where}: expected {type_name(tp)}, got "
                      f"{type(value).__name__} {value!r}")
  if value is None:
    raise ConfigError(f"{where}: must not be null (expected {type_name(tp)})")
  if dataclasses.is_dataclass(tp):
    return to_dataclass(tp, value, where)
  origin, args = typing.get_origin(tp), typing.get_args(tp)
  if origin is typing.Literal:
    if value not in args:
      raise ConfigError(f"{where}: must be one of {list(args)}, got {value!r}"
                        f"{suggest(str(value), [str(a) for a in args])}")
    return value
  if origin in (list, Sequence, tuple):
    if not isinstance(value, (list, tuple)):
      raise ConfigError(f"{where}: expected a list ({type_name(tp)}), got "
                        f"{type(value).__name__} {value!r}")
    if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
      if len(value) != len(args):
        raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
      return tuple(convert(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    item = args[0] if args else Any
    out = [convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    return tuple(out) if origin is tuple else out
  if origin in (dict, Mapping):
    if not isinstance(value, Mapping):
      raise ConfigError(f"{where}: expected a mapping ({type_name(tp)}), got "
                        f"{type(value).__name__} {value!r}")
    kt, vt = args if args else (Any, Any)
    return {convert(kt, k, where): convert(vt, v, join_key(where, k)) for k, v in value.items()}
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
      raise ConfigError(f"{where}: expected {type_name(tp)}, got "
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
  node = plain(node, prefix)
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    node = dataclasses.asdict(node)
  if not isinstance(node, Mapping):
    raise ConfigError(f"{prefix or 'config'}: expected a mapping ({cls.__name__}), got "
                      f"{type(node).__name__} {node!r}")
  fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
  hints = typing.get_type_hints(cls)
  for key in node:
    if key not in fields:
      raise ConfigError(f"{join_key(prefix, key)}: unknown key{suggest(str(key), list(fields))}"
                        f" (valid keys of {prefix or 'the config'}: {', '.join(fields)})")
  kwargs = {name: convert(hints[name], node[name], join_key(prefix, name)) for name in node}
  try:
    return cls(**kwargs)
  except ConfigError as e:  # a dataclass that validates itself (e.g. MAEConfig)
    raise ConfigError(f"{prefix}: {e}" if prefix else str(e)) from None


def get_value(cfg: Any, key: str) -> Any:
  """The value of a dotted ``key`` of a config dataclass."""
  node = cfg
  for part in key.split("."):
    node = getattr(node, part)
  return node


def to_yaml(cfg: Any) -> str:
  """YAML text of a config dataclass (every field, resolved): a run's ``config.yaml``."""
  data = dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else plain(cfg, "")
  return OmegaConf.to_yaml(OmegaConf.create(data))


# ---------------------------------------------------------------------- range checks


def check_positive(where: str, value: float) -> None:
  """``value > 0``, else a :class:`ConfigError` naming ``where``."""
  if not value > 0:
    raise ConfigError(f"{where} must be > 0, got {value}")


def check_count(where: str, value: float, upper: int, upper_name: str) -> None:
  """``value`` an integer in ``[1, upper]``, else a :class:`ConfigError` naming ``where`` and
  the bound (``upper_name=upper``)."""
  if int(value) != value or not 1 <= value <= upper:
    raise ConfigError(f"{where} must be an integer in [1, {upper_name}={upper}], got {value}")


def check_nonneg(where: str, value: float) -> None:
  """``value >= 0``, else a :class:`ConfigError` naming ``where``."""
  if not value >= 0:
    raise ConfigError(f"{where} must be >= 0, got {value}")


def check_pair(where: str, pair: Sequence[float], *, strict_low: bool) -> None:
  """``[low, high]`` with ``0 < low <= high`` (``strict_low``) or ``0 <= low <= high``."""
  if len(pair) != 2:
    raise ConfigError(f"{where} must be [low, high], got {list(pair)}")
  lo, hi = pair
  if not ((0 < lo) if strict_low else (0 <= lo)) or not lo <= hi:
    raise ConfigError(f"{where} must satisfy {'0 <' if strict_low else '0 <='} low <= high, "
                      f"got {list(pair)}")


def check_vector(where: str, v: Sequence[float], *, unit: bool = False) -> None:
  """Three finite numbers (a unit vector with ``unit``)."""
  if len(v) != 3 or not all(math.isfinite(x) for x in v):
    raise ConfigError(f"{where} must be 3 finite numbers, got {list(v)}")
  norm = math.sqrt(sum(x * x for x in v))
  if unit and abs(norm - 1.0) > 1e-3:
    raise ConfigError(f"{where} must be a unit vector, got {list(v)} (norm {norm:.3f})")
