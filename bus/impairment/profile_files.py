"""Impairment profile files: the built-in ``bus/profiles/<name>.toml`` (perfect, paper, heavy, silent, ...)
or any TOML file by path (a relative path that is not there from the working directory: the project's own file, such
as ``experiments/profiles/*.toml``), read into an :class:`~bus.impairment.profile.ImpairmentProfile`.

A missing file or malformed TOML raises ConfigError naming the file; a malformed profile, the key.
"""

from __future__ import annotations

from pathlib import Path

from bus.impairment.profile import ImpairmentProfile, profile_from_mapping
from configuration import ConfigError, project_path
from configuration.toml_files import read_toml

PROFILE_DIR = Path(__file__).resolve().parents[1] / "profiles"


def builtin_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> ImpairmentProfile:
    """A built-in profile by name, or a TOML file by path."""
    path = PROFILE_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        path = project_path(name_or_path)
    if not path.is_file():
        raise ConfigError(f"profile: {name_or_path!r} is neither a built-in profile ({', '.join(builtin_profiles())}) "
                          f"nor a file")
    return profile_from_mapping(read_toml(path), str(path))
