"""The in-process run as the launcher, the experiments and the benchmarks call it: an
:class:`antnav.swarm.Swarm` stepped to its length, with progress reported every
``status_every`` ticks. The loop itself is the Swarm's, the one every entry point runs."""

from __future__ import annotations

import time
from collections.abc import Callable

from antnav.base.settings import Profile
from antnav.base.settings.brain import BrainConfig
from antnav.base.settings.field import FieldConfig
from antnav.base.settings.world import WorldConfig
from antnav.swarm import Swarm
from antnav.world.scenario import Scenario

ProgressFn = Callable[[int, float, dict], None]

def configs_profile(world_config: WorldConfig, brain_config: BrainConfig,
                    field_config: FieldConfig) -> Profile:
    """A profile of bare configs, for callers that hold configs rather than a profile."""
    return Profile("configs", "configs given to run_inprocess", "run_inprocess",
                   world_config, brain_config, field_config)


def run_inprocess(scenario: Scenario, robots: int, ticks: int, seed: int, pheromone: bool,
                  world_config: WorldConfig = WorldConfig(),
                  brain_config: BrainConfig = BrainConfig(),
                  field_config: FieldConfig = FieldConfig(),
                  progress: ProgressFn | None = None,
                  should_stop: Callable[[], bool] = lambda: False, *,
                  profile: Profile | None = None, every: int = 0) -> Swarm:
    """``robots`` brains, the world and the field, stepped ``ticks`` times. The configs
    default to the ``default`` profile's (a bare config class is its values); give a
    profile's ``world``, ``brain`` and ``field`` for another (antnav.base.settings), or the
    profile itself. ``progress(tick, ticks_per_s, totals)`` every ``status_every`` ticks."""
    profile = profile or configs_profile(world_config, brain_config, field_config)
    swarm = Swarm(scenario, robots, seed, pheromone, profile, ticks=ticks, every=every)
    if progress is not None:
        started = time.perf_counter()

        def report(s: Swarm) -> None:
            elapsed = time.perf_counter() - started
            progress(s.tick, s.tick / elapsed if elapsed > 0 else 0.0, s.totals)

        swarm.observe(report, every=profile.world.status_every)
    swarm.run(ticks, should_stop=should_stop)
    return swarm
