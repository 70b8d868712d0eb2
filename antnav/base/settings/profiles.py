"""Profiles: a named reconstruction of the paper, every value of a run, as the config classes.

    profile = load_profile("default")    # or "legacy", "literal", a path
    profile.world, profile.body, profile.brain, profile.field

A profile file (:mod:`antnav.base.settings.files`) names values by table; a key it leaves
out takes the field's default, written beside the field in this folder's world_config.py,
brain_config.py and field_config.py (the ``default`` profile is those defaults). The launcher,
the experiments, the bridge and the Python API load their profiles here; a component started
by hand takes its own config from a run config (run_config.json) with
:func:`config_from_dict`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .brain_config import BrainConfig
from .checks import ProfileError, check_names, config_from_dict
from .field_config import FieldConfig
from .files import DEFAULT, builtin_names, check_tables, profile_toml, read_profile, values_hash
from .world_config import BodyConfig, WorldConfig

# Table name in a profile file -> the dataclass it configures.
TABLES: dict[str, type] = {"world": WorldConfig, "body": BodyConfig, "brain": BrainConfig,
                           "pheromone": FieldConfig}


@dataclass(frozen=True)
class Profile:
    """A named set of every value a run uses: ``world`` (with its ``body``), ``brain`` and
    ``field`` (the pheromone's), from a built-in profile or a file (:func:`load_profile`)."""

    name: str
    description: str
    source: str          # "built-in <name>" or the file's absolute path
    world: WorldConfig   # with its body
    brain: BrainConfig
    field: FieldConfig

    @property
    def body(self) -> BodyConfig:
        """The robots' body (``world.body``)."""
        return self.world.body

    def values(self) -> dict[str, dict[str, Any]]:
        """Every configured value, by table (the layout of a profile file)."""
        world = self.world.to_dict()
        world.pop("body")
        return {"world": world, "body": dataclasses.asdict(self.world.body),
                "brain": self.brain.to_dict(), "pheromone": self.field.to_dict()}

    def to_dict(self) -> dict[str, Any]:
        """The profile's name, description, source and every value, as plain data."""
        return {"name": self.name, "description": self.description, "source": self.source,
                **self.values()}

    def values_hash(self) -> str:
        """A digest of every value (not the name or description): runs under two profiles
        with the same values are the same runs; any changed value gives another digest."""
        return values_hash(self.values())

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
        return profile_toml(self.name, self.description, self.values())


def load_profile(name_or_path: str | Path) -> Profile:
    """A built-in profile by name (``default``, ``legacy``, ``literal``, ...) or a TOML
    file."""
    read = read_profile(name_or_path, list(TABLES))
    return _build(read.tables, read.source, name=read.name, description=read.description,
                  source=read.source)


def apply_overrides(profile: Profile, overrides: dict, *, name: str | None = None,
                    description: str | None = None, where: str = "overrides") -> Profile:
    """``profile`` with the values of ``overrides`` ({table: {key: value}}, the layout of a
    profile file) replaced, validated as a profile file is; ``where`` names the overrides
    in error messages."""
    if not isinstance(overrides, dict):
        raise ProfileError(f"{where}: expected tables {', '.join(TABLES)}, got {overrides!r}")
    check_tables(where, overrides, list(TABLES))
    values = profile.values()
    for table, given in overrides.items():
        if not isinstance(given, dict):
            raise ProfileError(f"{where}: [{table}] must be a table of keys, got {given!r}")
        values[table] = {**values[table], **given}
    return _build(values, where,
                  name=profile.name if name is None else name,
                  description=profile.description if description is None else description,
                  source=profile.source)


def _build(values: dict, where: str, *, name: str, description: str, source: str) -> Profile:
    """A Profile from complete or partial tables (unset keys: the fields' defaults)."""
    check_names(where, "world", values["world"],
                [f.name for f in dataclasses.fields(WorldConfig)], nested=("body",))
    body = config_from_dict(BodyConfig, values["body"], where, "body")
    world = config_from_dict(WorldConfig, {**values["world"], "body": body}, where, "world")
    brain = config_from_dict(BrainConfig, values["brain"], where, "brain")
    field = config_from_dict(FieldConfig, values["pheromone"], where, "pheromone")
    return Profile(name, description, source, world, brain, field)


def default_run_config() -> dict[str, Any]:
    """The ``default`` profile as a run config: what a world or store started by hand, with no
    ``--run-config``, runs (the launcher always passes one)."""
    return load_profile(DEFAULT).run_config()


__all__ = ["DEFAULT", "TABLES", "Profile", "ProfileError", "apply_overrides", "builtin_names",
           "default_run_config", "load_profile"]
