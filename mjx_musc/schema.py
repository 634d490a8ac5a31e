"""Strict conversion of YAML / Hydra / OmegaConf nodes into typed dataclass schemas.

The lowest layer of the configs: it imports nothing of the project but its errors, so a
component (the body, the MAE, a runner) can declare its config dataclass beside its code
and convert a node into it without importing the experiments' schemas
(:mod:`mjx_musc.runners.config`). :func:`to_dataclass` rejects unknown keys (suggesting the
closest valid one) and wrong types, naming the full dotted key.
"""

from __future__ import annotations

import dataclasses
import difflib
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
