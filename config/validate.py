"""Builds frozen dataclasses from parsed YAML, naming the key path of every mistake.

The record types declare their constraints in field metadata (``gt``, ``ge``, ``le``, ``lt``,
``choices``, ``min_len``); this module checks types and those constraints generically so each
record type stays a plain declaration.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Union


class ConfigError(Exception):
    """A mistake in a configuration file: ``path`` is the key path, ``message`` what is wrong."""

    def __init__(self, path: str, message: str, file: str = "") -> None:
        self.path = path
        self.message = message
        self.file = file
        super().__init__(self.line())

    def line(self) -> str:
        where = f"{self.file}: " if self.file else ""
        key = f"{self.path}: " if self.path else ""
        return f"config error: {where}{key}{self.message}"

    def in_file(self, file: str) -> ConfigError:
        return ConfigError(self.path, self.message, file)


def field(default: Any = dataclasses.MISSING, **constraints: Any) -> Any:
    """A dataclass field carrying validation constraints in its metadata."""
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=constraints)
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed in config records")
    return dataclasses.field(default=default, metadata=constraints)


def join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def build(cls: type, data: Any, path: str = "") -> Any:
    """Validate ``data`` (from ``yaml.safe_load``) against dataclass ``cls`` and build it."""
    if not isinstance(data, dict):
        raise ConfigError(path, f"must be a mapping, got {_kind(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(join(path, str(key)), f"unknown key (expected one of: {known})")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        sub = join(path, name)
        if name in data:
            values[name] = _check(_coerce(hints[name], data[name], sub), f.metadata, sub)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(sub, "missing")
    obj = cls(**values)
    check = getattr(obj, "validate", None)
    if check is not None:
        check(path)
    return obj


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )


def _coerce(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            if len(args) < len(typing.get_args(tp)):
                return None
            raise ConfigError(path, "must not be empty")
        return _coerce(args[0], value, path)
    if origin is tuple:
        if not isinstance(value, list):
            raise ConfigError(path, f"must be a list, got {_kind(value)}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, join(path, i)) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(path, f"must have {len(args)} entries, got {len(value)}")
        return tuple(_coerce(a, v, join(path, i)) for i, (a, v) in enumerate(zip(args, value)))
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, f"must be true or false, got {_kind(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"must be an integer, got {_kind(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"must be a number, got {_kind(value)}")
        if not math.isfinite(value):
            raise ConfigError(path, "must be a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {_kind(value)}")
        return value
    raise TypeError(f"unsupported config field type {tp!r} at {path}")


def _check(value: Any, meta: typing.Mapping[str, Any], path: str) -> Any:
    if value is None:
        return value
    if "gt" in meta and not value > meta["gt"]:
        raise ConfigError(path, f"must be > {meta['gt']}")
    if "ge" in meta and not value >= meta["ge"]:
        raise ConfigError(path, f"must be >= {meta['ge']}")
    if "lt" in meta and not value < meta["lt"]:
        raise ConfigError(path, f"must be < {meta['lt']}")
    if "le" in meta and not value <= meta["le"]:
        raise ConfigError(path, f"must be <= {meta['le']}")
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(path, f"must be one of {', '.join(map(str, meta['choices']))}")
    if "min_len" in meta and len(value) < meta["min_len"]:
        raise ConfigError(path, f"must have at least {meta['min_len']} entries")
    if "each_gt" in meta:
        for i, v in enumerate(value):
            if not v > meta["each_gt"]:
                raise ConfigError(join(path, i), f"must be > {meta['each_gt']}")
    return value


def unique(names: list[str], path: str, what: str) -> None:
    """ConfigError at the first of ``names`` (the list at ``path``) that repeats an earlier one."""
    seen: set[str] = set()
    for i, name in enumerate(names):
        if name in seen:
            raise ConfigError(join(path, i), f"duplicate {what} {name!r}")
        seen.add(name)
