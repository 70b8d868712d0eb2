"""Profile files: a named reconstruction of the paper that fixes every configurable value.

A profile is a TOML file (docs/CONFIG.md, "Profiles")::

    name = "legacy"
    description = "..."
    [world]      # WorldConfig fields, except body
    [body]       # BodyConfig fields
    [brain]      # BrainConfig fields
    [pheromone]  # FieldConfig fields

Built-in profiles ship in ``antnav/profiles/`` and are found by name; anything else is a path.
This module reads, checks and writes such files over whatever tables it is handed; which
config class each table fills, and how they nest, is :mod:`antnav.base.settings.profiles`'.
Every error is a :class:`ProfileError` with one line naming the file, table and key. Pure:
no zenoh, no processes.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .checks import ProfileError, toml_value

DEFAULT = "default"          # the profile a run uses when none is named
PROFILE_FOLDER = "profiles"  # built-in profiles: antnav/profiles/NAME.toml
PROFILE_SUFFIX = ".toml"
# Names built-in profiles no longer answer to: old name -> the name now. Refused, naming the
# new one, so that an old command fails saying what to type instead of running something else.
RENAMED_PROFILES = {"issue12": "first-search"}
TOP_KEYS = ("name", "description")


@functools.cache
def builtin_profile_text(name: str) -> str | None:
    """The text of built-in profile ``name`` (None: there is none). Cached: the package's
    files do not change while a process runs."""
    resource = resources.files("antnav") / PROFILE_FOLDER / f"{name}{PROFILE_SUFFIX}"
    return resource.read_text(encoding="utf-8") if resource.is_file() else None


@dataclass(frozen=True)
class ProfileFile:
    """A profile file as read: its tables' keys and values, not yet checked against the
    config classes."""

    name: str
    description: str
    source: str                       # "built-in <name>" or the file's absolute path
    tables: dict[str, dict[str, Any]]  # every table named, empty when the file has none


def builtin_names() -> list[str]:
    folder = resources.files("antnav") / PROFILE_FOLDER
    return sorted(p.name[:-len(PROFILE_SUFFIX)] for p in folder.iterdir()
                  if p.name.endswith(PROFILE_SUFFIX))


def read_profile(name_or_path: str | Path, tables: Sequence[str]) -> ProfileFile:
    """A built-in profile by name (``antnav/profiles/NAME.toml``, see builtin_names) or a
    TOML file, whose tables must be among ``tables``."""
    text = str(name_or_path)
    path = Path(text)
    if re.fullmatch(r"[A-Za-z0-9_-]+", text) and not path.is_file():
        if text in RENAMED_PROFILES:
            raise ProfileError(f"{text}: that profile is now called {RENAMED_PROFILES[text]}")
        builtin = builtin_profile_text(text)
        if builtin is None:
            raise ProfileError(f"unknown profile {text!r}: the built-in ones are "
                               f"{', '.join(builtin_names())}; or give a path to a .toml file")
        return _parse(builtin, f"built-in {text}", text, tables)
    if not path.is_file():
        raise ProfileError(f"{text}: no such profile file")
    try:
        data = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{text}: cannot read: {exc}") from exc
    return _parse(data, str(path.resolve()), path.stem, tables)


def check_tables(where: str, data: dict, tables: Sequence[str]) -> None:
    """Every key of ``data`` is one of ``tables`` (the top-level keys aside)."""
    listed = ", ".join(f"[{t}]" for t in tables)
    for key, value in data.items():
        if key in tables:
            continue
        if not isinstance(value, dict):
            raise ProfileError(f"{where}: unknown key {key!r}; the top level holds "
                               f"{', '.join(TOP_KEYS)} and the tables {listed}")
        near = difflib.get_close_matches(str(key), list(tables), n=1)
        raise ProfileError(f"{where}: unknown table [{key}]; the tables are {listed}"
                           + (f" (did you mean [{near[0]}]?)" if near else ""))


def values_hash(values: dict[str, dict[str, Any]]) -> str:
    """A digest of a profile's values, by table (not its name or description): runs under two
    profiles with the same values are the same runs; any changed value gives another digest."""
    canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def profile_toml(name: str, description: str, values: dict[str, dict[str, Any]]) -> str:
    """A profile file holding ``values`` (by table), which reads back to the same values."""
    lines = [f"name = {toml_value(name)}", f"description = {toml_value(description)}"]
    for table, given in values.items():
        lines += ["", f"[{table}]"]
        lines += [f"{key} = {toml_value(v)}" for key, v in given.items() if v is not None]
    return "\n".join(lines) + "\n"


def _parse(text: str, where: str, default_name: str, tables: Sequence[str]) -> ProfileFile:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{where}: not valid TOML: {exc}") from None
    for key in TOP_KEYS:
        if key in data and not isinstance(data[key], str):
            raise ProfileError(f"{where}: {key} must be a string, got {data[key]!r}")
    given = {k: v for k, v in data.items() if k not in TOP_KEYS}
    check_tables(where, given, tables)
    for table, values in given.items():
        if not isinstance(values, dict):
            raise ProfileError(f"{where}: {table} must be a table ([{table}]), got {values!r}")
    return ProfileFile(data.get("name", default_name), data.get("description", ""), where,
                       {t: given.get(t, {}) for t in tables})


__all__ = ["DEFAULT", "RENAMED_PROFILES", "ProfileError", "ProfileFile", "builtin_names",
           "check_tables", "profile_toml", "read_profile", "values_hash"]
