"""Validated configuration: plain tables (read from TOML by :mod:`configuration.toml_files`) into frozen
dataclasses, with errors that name the key.

A config class is a frozen dataclass whose fields carry their constraints in ``field(metadata=...)``:
``bounds(lo, hi)`` for numbers (inclusive; ``None`` for open), ``choices(...)`` for strings. Nested
dataclasses are nested tables; tuples are TOML arrays. Unknown keys, wrong types and out-of-range
values raise :class:`ConfigError` with the dotted key, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

PROJECT_ROOT = Path(__file__).resolve().parents[1]
"""Where the project's packages are: the repository, or site-packages after a regular ``pip install``."""


def project_path(path: str | Path) -> Path:
    """``path`` as given when it exists from the working directory; else, when relative, the project's own file of
    that name (the shipped checkpoints and experiment files travel with the installed packages); else as given."""
    given = Path(path)
    if given.exists() or given.is_absolute():
        return given
    shipped = PROJECT_ROOT / given
    return shipped if shipped.exists() else given


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type, or out of its allowed range."""


def bounds(lo: float | None = None, hi: float | None = None, **extra: Any) -> dict[str, Any]:
    """Field metadata: the value (or every element of a tuple) lies in [lo, hi]."""
    return {"bounds": (lo, hi), **extra}


def choices(*allowed: str, **extra: Any) -> dict[str, Any]:
    """Field metadata: the value is one of ``allowed``."""
    return {"choices": allowed, **extra}


def _describe_bounds(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"


def _check_scalar(key: str, value: Any, kind: type, meta: Mapping[str, Any]) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if kind in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and not isinstance(value, int)):
            raise ConfigError(f"{key}: expected {kind.__name__}, got {value!r}")
        value = kind(value)
        lo, hi = meta.get("bounds", (None, None))
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ConfigError(f"{key}: {value!r} is outside the allowed range {_describe_bounds(lo, hi)}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        allowed = meta.get("choices")
        if allowed is not None and value not in allowed:
            raise ConfigError(f"{key}: {value!r} is not one of {', '.join(map(repr, allowed))}")
        return value
    raise TypeError(f"{key}: unsupported config field type {kind!r}")


def _convert(key: str, value: Any, annotation: Any, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(key, value, inner, meta)
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a table, got {value!r}")
        return from_mapping(annotation, value, prefix=f"{key}.")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected an array, got {value!r}")
        element = args[0]
        min_length = meta.get("min_length", 0)
        if len(value) < min_length:
            raise ConfigError(f"{key}: expected at least {min_length} elements, got {len(value)}")
        return tuple(_check_scalar(f"{key}[{k}]", v, element, meta) for k, v in enumerate(value))
    return _check_scalar(key, value, annotation, meta)


def from_mapping(cls: type[T], data: Mapping[str, Any], *, prefix: str = "") -> T:
    """Build the dataclass ``cls`` from ``data``, validating every key (see the module docstring)."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key (allowed keys: {', '.join(sorted(fields))})"
        )
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _convert(f"{prefix}{name}", value, hints[name], fields[name].metadata)
    instance = cls(**kwargs)
    validate = getattr(instance, "validate", None)
    if validate is not None:
        validate()
    return instance


def to_mapping(instance: Any) -> dict[str, Any]:
    """The plain-data form of a config dataclass (tuples become lists), ready for TOML or JSON."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if getattr(value, f.name) is not None}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return value

    return plain(instance)
