"""The run's configuration as the world takes it: ``run_config.json`` (what the launcher
writes from a profile, ``Profile.run_config()``) back to a :class:`antnav.profiles.Profile`,
checked as a profile file is. Keys it leaves out take the config classes' defaults, as the
store and the robots fill them from the same file."""

from __future__ import annotations

from antnav.profiles import Profile, ProfileError, apply_overrides
from pheromone.config import FieldConfig
from robot.config import BrainConfig

from .config import WorldConfig

# run_config.json's tables, beside its "profile" record; "world" holds "body".
TABLES = ("world", "brain", "pheromone")


def profile_of(run_config: dict, where: str) -> Profile:
    """The profile ``run_config`` spells out; ``where`` names it in a ProfileError."""
    if not isinstance(run_config, dict):
        raise ProfileError(f"{where}: not a JSON object")
    record = run_config.get("profile")
    record = record if isinstance(record, dict) else {}
    world = run_config.get("world", {})
    if not isinstance(world, dict) or not isinstance(world.get("body", {}), dict):
        raise ProfileError(f"{where}: [world] must be a table with a [body] table")
    tables = {"world": {k: v for k, v in world.items() if k != "body"},
              "body": world.get("body", {}),
              **{t: run_config[t] for t in TABLES[1:] if t in run_config}}
    base = Profile(name=str(record.get("name", "run config")), description="",
                   source=str(record.get("source", where)), world=WorldConfig(),
                   brain=BrainConfig(), field=FieldConfig())
    return apply_overrides(base, tables, where=where)
