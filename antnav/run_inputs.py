"""What a run is asked for, resolved and checked once: the scenario, the profile, how many
robots for how many ticks, the seed, the pheromone arm and the series' period.

:class:`antnav.Swarm` (the model), ``antnav.run`` and ``launch.py`` (through the launcher's
plan) all resolve their inputs here, so a default is taken and a value refused by one rule,
with the parameter named as the caller spells it (``--robots`` or ``robots``). Light: it
loads neither the simulation nor numba, so a distributed launcher plans with it too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from antnav.base import values
from antnav.base.settings import Profile, load_profile
from antnav.world.scenario import Scenario, load_scenario, robot_count


@dataclass(frozen=True)
class RunInputs:
    """A run's inputs, each resolved (defaults taken) and checked."""

    scenario: Scenario
    profile: Profile
    robots: int      # the scenario's unless asked
    ticks: int       # the scenario's iterations unless asked
    seed: int
    pheromone: bool
    every: int = 0   # each robot's state every this many ticks (0: no series)


def resolve_inputs(*, scenario: Any, profile: Any, robots: Any = None, ticks: Any = None,
                   seed: Any = 1, pheromone: Any = True, every: Any = 0,
                   min_robots: int = 1,
                   spell: values.Spelling = values.KEYWORD) -> RunInputs:
    """The inputs as given, resolved: ``scenario`` a built-in name, a scenario file or a
    Scenario; ``profile`` a built-in name, a profile file or a Profile; ``robots`` and
    ``ticks`` None for the scenario's; ``robots`` at least ``min_robots`` (0: a world robots
    attach to) and no more than the arena holds. A wrong type is a TypeError, a bad value a
    ValueError (a bad scenario ScenarioError, a bad profile ProfileError, both ValueErrors),
    naming the parameter as ``spell`` does."""
    if not isinstance(scenario, str | Path | Scenario):
        raise TypeError(f"{spell.name('scenario')} must be a name, a file or a Scenario, "
                        f"got {scenario!r}")
    if not isinstance(profile, str | Path | Profile):
        raise TypeError(f"{spell.name('profile')} must be a name, a file or a Profile, "
                        f"got {profile!r}")
    seed = values.seed(seed, spell.name("seed"))
    arm = values.pheromone(pheromone, spell.name("pheromone"))
    every = values.integer(spell.name("every"), every, minimum=0)
    ticks = values.optional_integer(spell.name("ticks"), ticks, minimum=1)
    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    profile = profile if isinstance(profile, Profile) else load_profile(profile)
    robots = robot_count(scenario, robots, seed=seed, radius=profile.body.radius,
                         minimum=min_robots, spell=spell)
    return RunInputs(scenario, profile, robots, scenario.ticks if ticks is None else ticks,
                     seed, arm, every)


__all__ = ["RunInputs", "resolve_inputs"]
