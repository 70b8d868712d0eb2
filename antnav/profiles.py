"""Profiles: a named reconstruction of the paper that fixes every configurable value.

A profile is a TOML file (docs/CONFIG.md, "Profiles")::

    name = "legacy"
    description = "..."
    [world]      # WorldConfig fields, except body
    [body]       # BodyConfig fields
    [brain]      # BrainConfig fields
    [pheromone]  # FieldConfig fields

Unset keys take the dataclass defaults. Built-in profiles ship in ``antnav/profiles/``
and are found by name; anything else is a path. Loading works over the dataclasses'
fields and type hints, so a field added to a config class is a profile key at once.
Every error is a :class:`ProfileError` with one line naming the file, table and key.
Pure: no zenoh, no processes.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from antnav.configs import ProfileError, check_names, config_from_dict, toml_value
from pheromone.config import FieldConfig
from robot.config import BrainConfig
from world.config import BodyConfig, WorldConfig

DEFAULT = "default"
BUILTIN_SUFFIX = ".toml"
TOP_KEYS = ("name", "description")
# Table name in a profile file -> the dataclass it configures.
TABLES: dict[str, type] = {"world": WorldConfig, "body": BodyConfig, "brain": BrainConfig,
                           "pheromone": FieldConfig}


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    source: str          # "built-in <name>" or the file's absolute path
    world: WorldConfig   # with its body
    brain: BrainConfig
    field: FieldConfig

    @property
    def body(self) -> BodyConfig:
        return self.world.body

    def values(self) -> dict[str, dict[str, Any]]:
        """Every configured value, by table (the layout of a profile file)."""
        world = self.world.to_dict()
        world.pop("body")
        return {"world": world, "body": dataclasses.asdict(self.world.body),
                "brain": self.brain.to_dict(), "pheromone": self.field.to_dict()}

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "source": self.source,
                **self.values()}

    def values_hash(self) -> str:
        """A digest of every value (not the name or description): runs under two profiles
        with the same values are the same runs; any changed value gives another digest."""
        canonical = json.dumps(self.values(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    def record(self) -> dict[str, str]:
        """What summary.json keeps of the profile beside its values."""
        return {"name": self.name, "source": self.source, "hash": self.values_hash()}

    def run_config(self) -> dict[str, Any]:
        """The run's configuration as the world, store and robots take it (run_config.json,
        world/info) and summary.json records it: this profile's record and every value
        (``world`` holding its ``body``, as WorldConfig.to_dict() gives it)."""
        return {"profile": self.record(), "world": self.world.to_dict(),
                "brain": self.brain.to_dict(), "pheromone": self.field.to_dict()}

    def to_toml(self) -> str:
        """This profile as a file that loads back to the same values."""
        lines = [f"name = {toml_value(self.name)}",
                 f"description = {toml_value(self.description)}"]
        for table, values in self.values().items():
            lines += ["", f"[{table}]"]
            lines += [f"{key} = {toml_value(v)}" for key, v in values.items() if v is not None]
        return "\n".join(lines) + "\n"


def builtin_names() -> list[str]:
    folder = resources.files("antnav") / "profiles"
    return sorted(p.name[:-len(BUILTIN_SUFFIX)] for p in folder.iterdir()
                  if p.name.endswith(BUILTIN_SUFFIX))


def load_profile(name_or_path: str | Path) -> Profile:
    """A built-in profile by name (``default``, ``legacy``, ``literal``) or a TOML file."""
    text = str(name_or_path)
    path = Path(text)
    if re.fullmatch(r"[A-Za-z0-9_-]+", text) and not path.is_file():
        resource = resources.files("antnav") / "profiles" / f"{text}{BUILTIN_SUFFIX}"
        if not resource.is_file():
            raise ProfileError(f"unknown profile {text!r}: the built-in ones are "
                               f"{', '.join(builtin_names())}; or give a path to a .toml file")
        return _parse(resource.read_text(), f"built-in {text}", default_name=text)
    if not path.is_file():
        raise ProfileError(f"{text}: no such profile file")
    try:
        data = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{text}: cannot read: {exc}") from exc
    return _parse(data, str(path.resolve()), default_name=path.stem)


def apply_overrides(profile: Profile, overrides: dict, *, name: str | None = None,
                    description: str | None = None, where: str = "overrides") -> Profile:
    """``profile`` with the values of ``overrides`` ({table: {key: value}}, the layout of a
    profile file) replaced, validated as a profile file is; ``where`` names the overrides
    in error messages."""
    if not isinstance(overrides, dict):
        raise ProfileError(f"{where}: expected tables {', '.join(TABLES)}, got {overrides!r}")
    _check_tables(where, overrides)
    values = profile.values()
    for table, given in overrides.items():
        if not isinstance(given, dict):
            raise ProfileError(f"{where}: [{table}] must be a table of keys, got {given!r}")
        values[table] = {**values[table], **given}
    return _build(values, where,
                  name=profile.name if name is None else name,
                  description=profile.description if description is None else description,
                  source=profile.source)


# -- parsing ------------------------------------------------------------------


def _check_tables(where: str, data: dict) -> None:
    for key, value in data.items():
        if key in TABLES:
            continue
        if not isinstance(value, dict):
            raise ProfileError(f"{where}: unknown key {key!r}; the top level holds "
                               f"{', '.join(TOP_KEYS)} and the tables {_table_list()}")
        near = difflib.get_close_matches(str(key), list(TABLES), n=1)
        raise ProfileError(f"{where}: unknown table [{key}]; the tables are {_table_list()}"
                           + (f" (did you mean [{near[0]}]?)" if near else ""))


def _table_list() -> str:
    return ", ".join(f"[{t}]" for t in TABLES)


def _parse(text: str, where: str, default_name: str) -> Profile:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{where}: not valid TOML: {exc}") from None
    for key in TOP_KEYS:
        if key in data and not isinstance(data[key], str):
            raise ProfileError(f"{where}: {key} must be a string, got {data[key]!r}")
    tables = {k: v for k, v in data.items() if k not in TOP_KEYS}
    _check_tables(where, tables)
    for table, given in tables.items():
        if not isinstance(given, dict):
            raise ProfileError(f"{where}: {table} must be a table ([{table}]), got {given!r}")
    return _build({t: tables.get(t, {}) for t in TABLES}, where,
                  name=data.get("name", default_name), description=data.get("description", ""),
                  source=where)


def _build(values: dict, where: str, *, name: str, description: str, source: str) -> Profile:
    """A Profile from complete or partial tables (unset keys: the dataclass defaults)."""
    check_names(where, "world", values["world"],
                [f.name for f in dataclasses.fields(WorldConfig)], nested=("body",))
    body = config_from_dict(BodyConfig, values["body"], where, "body")
    world = config_from_dict(WorldConfig, {**values["world"], "body": body}, where, "world")
    brain = config_from_dict(BrainConfig, values["brain"], where, "brain")
    field = config_from_dict(FieldConfig, values["pheromone"], where, "pheromone")
    return Profile(name, description, source, world, brain, field)



__all__ = ["DEFAULT", "TABLES", "Profile", "ProfileError", "apply_overrides", "builtin_names",
           "config_from_dict", "load_profile"]
