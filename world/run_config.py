"""The run's configuration as the world takes it from ``run_config.json`` (what the launcher
writes from a profile: ``world`` holding ``body``, ``brain``, ``pheromone``).

The world builds its own config with the base's checker (:mod:`antnav.base.settings.checks`),
as the store and the robots build theirs from the same file. Of the store's field it needs
two values, to write the empty final field of a run without pheromone. Keys the file leaves
out take the fields' defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from antnav.base.settings.checks import ProfileError, check_value, config_from_dict
from antnav.base.settings.field_config import FieldConfig
from antnav.base.settings.world_config import BodyConfig, WorldConfig


@dataclass(frozen=True)
class FieldShape:
    """What the world knows of the store's field: its cells and their highest concentration."""
    cell_size: float
    sigma_max: int


def world_config_of(run_config: dict, where: str) -> WorldConfig:
    """The run's WorldConfig (with its body) from the run config's ``world`` table."""
    data = run_config.get("world", {})
    if not isinstance(data, dict) or not isinstance(data.get("body", {}), dict):
        raise ProfileError(f"{where}: [world] must be a table with a [body] table")
    data = dict(data)
    body = config_from_dict(BodyConfig, data.pop("body", {}), where, "body")
    return config_from_dict(WorldConfig, {**data, "body": body}, where, "world")


def field_shape_of(run_config: dict, where: str) -> FieldShape:
    """The field's ``cell_size`` and ``sigma_max`` from the run config's ``pheromone`` table
    (the store checks the whole table; these two must be numbers the world can use)."""
    given = run_config.get("pheromone", {})
    if not isinstance(given, dict):
        raise ProfileError(f"{where}: [pheromone] must be a table of keys, got {given!r}")
    values = {**FieldConfig().to_dict(), **given}
    ok_cell, cell = check_value(values.get("cell_size"), float)
    ok_sigma, sigma = check_value(values.get("sigma_max"), int)
    if not (ok_cell and math.isfinite(cell) and cell > 0):
        raise ProfileError(f"{where}: [pheromone] cell_size = {values.get('cell_size')!r}: "
                           f"expected a positive number")
    if not (ok_sigma and sigma >= 1):
        raise ProfileError(f"{where}: [pheromone] sigma_max = {values.get('sigma_max')!r}: "
                           f"expected an integer >= 1")
    return FieldShape(cell_size=cell, sigma_max=sigma)
