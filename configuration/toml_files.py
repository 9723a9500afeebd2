"""Configuration files: TOML text into plain data, and into validated config dataclasses.

Kept apart from :mod:`configuration` so that what a Robotarium package ships (the validation, not
the file reading) imports nothing the Robotarium's Python 3.10 lacks: ``tomllib`` is 3.11's. On 3.10 (a robot's
computer with ROS 2 Humble) the core install brings ``tomli``, the same parser under another name.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, TypeVar

from configuration import ConfigError, from_mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

T = TypeVar("T")


def parse_toml(text: str, source: str | Path) -> dict[str, Any]:
    """The tables of ``text``; a syntax error is a ConfigError naming ``source`` (the file)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML: {error}") from error


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of the TOML file ``path``."""
    return parse_toml(Path(path).read_text(), path)


def load_toml(cls: type[T], path: str | Path) -> T:
    """Read a TOML file into the config dataclass ``cls``; every error names the file or the key."""
    return from_mapping(cls, read_toml(path))
