"""A world server driven in-process, without Zenoh: a MemoryLink, a clock the test moves."""

from __future__ import annotations

from antnav.base.protocol import Keys
from antnav.base.settings.world_config import WorldConfig
from antnav.world.scenario import load_scenario
from antnav.world.server import ServerOptions, WorldServer
from antnav.world.sim import World
from antnav.world.wire import MemoryLink, RobotToken, StoreToken

KEYS = Keys()


class FakeTime:
    """A monotonic clock that moves only when told."""

    def __init__(self, start: float = 1000.0) -> None:
        self.t = start

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


def memory_server(robots: int = 3, *, scenario: str = "fig4", seed: int = 1, ticks: int = 10,
                  pheromone: bool = True, now=None, link: MemoryLink | None = None,
                  **options) -> WorldServer:
    """A world on a MemoryLink whose robots 0..robots-1 (and store, with pheromone on) are up
    and whose tick 0 is in play: its Senses went out."""
    link = link or MemoryLink()
    server = WorldServer(link, World(load_scenario(scenario), WorldConfig(), seed=seed),
                         ServerOptions(ticks=ticks, expected_robots=list(range(robots)),
                                       pheromone=pheromone, **options),
                         now=now or FakeTime())
    link.arrive(*(RobotToken(KEYS.robot_alive(r), True) for r in range(robots)))
    if pheromone:
        link.arrive(StoreToken(True))
    server.open()
    for _ in range(robots + 2):
        server.step()
    assert server.clock.tick == 0, "tick 0 did not start"
    return server
