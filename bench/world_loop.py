"""The world server's own cost per lockstep tick, in one process, without Zenoh.

The real server code (and its Zenoh shell, world/zenoh_link.py) runs over a fake zenoh
session whose robots answer each Sense at once and whose store answers every batched read,
so no IPC and no other process is measured: the world's loop, its parts, World.step and
the messages' encoding. ``--no-physics`` replaces World.step by a tick count, leaving the
loop alone. CPU time is taken from tick 500 (start-up and compilation left out) to the end.

``--against CHECKOUT`` loads that checkout's world/server.py (the one-class server of
older versions, or one over a Link) into this same process, beside this tree's
(the rest of world/ is this tree's), and alternates the two: a fair before/after on a
noisy machine, where separate processes differ by more than the loops do.

    python bench/world_loop.py                                  # this tree, 5 robots
    python bench/world_loop.py --against ../old-checkout --repeat 10 [--no-physics]
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import logging
import statistics
import sys
import time
from pathlib import Path

import zenoh

from antnav.base.protocol import (
    Act,
    Keys,
    PheromoneBatchQuery,
    PheromoneBatchReading,
    Sense,
    encode,
)
from antnav.base.settings.world_config import WorldConfig
from antnav.world.scenario import load_scenario
from antnav.world.sim import World

KEYS = Keys()
FROM_TICK = 500


class _Bytes:
    def __init__(self, b: bytes) -> None:
        self._b = b

    def to_bytes(self) -> bytes:
        return self._b


class _Sample:
    def __init__(self, key: str, payload: bytes = b"") -> None:
        self.key_expr, self.payload, self.kind = key, _Bytes(payload), zenoh.SampleKind.PUT


class _Reply:
    def __init__(self, payload: bytes) -> None:
        self.ok = _Sample("", payload)


class _Entity:
    def undeclare(self) -> None:
        pass


class _Matching:
    matching = False  # no viewer: scenes are not built


class _Publisher(_Entity):
    def __init__(self, session: _Session, key: str) -> None:
        self.session, self.key, self.matching_status = session, key, _Matching()

    def put(self, payload: bytes) -> None:
        self.session.published(self.key, payload)


class _Querier(_Entity):
    def get(self, payload: bytes) -> list[_Reply]:
        q = PheromoneBatchQuery.from_wire(payload)
        return [_Reply(encode(PheromoneBatchReading(tick=q.tick, kinds=["none"] * len(q.robots),
                                                    concentrations=[0] * len(q.robots))))]


class _Liveliness:
    def __init__(self, session: _Session) -> None:
        self.session = session

    def declare_subscriber(self, key: str, history: bool = True, handler=None) -> _Entity:
        self.session.tokens[key] = handler
        return _Entity()

    def declare_token(self, key: str) -> _Entity:
        return _Entity()


class _Session:
    """What the server declares, and robots that answer every Sense at once."""

    def __init__(self, robots: int) -> None:
        self.robots = robots
        self.subscribers: dict = {}
        self.tokens: dict = {}

    def declare_subscriber(self, key: str, handler) -> _Entity:
        self.subscribers[key] = handler
        return _Entity()

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self)

    def declare_queryable(self, key: str, handler) -> _Entity:
        return _Entity()

    def declare_publisher(self, key: str, **_) -> _Publisher:
        return _Publisher(self, key)

    def declare_querier(self, key: str, **_) -> _Querier:
        return _Querier()

    def put(self, key: str, payload: bytes) -> None:
        pass

    def get(self, key: str, timeout: float | None = None) -> list:
        return []

    def published(self, key: str, payload: bytes) -> None:
        if key.endswith("/sense"):
            s = Sense.from_wire(payload)
            h = s.tick * 7 + s.robot * 3
            act = Act(tick=s.tick, robot=s.robot, turn=float(h % 31 - 15), speed_step=h % 3 - 1,
                      retrace=0, events=[])
            self.subscribers[KEYS.act_all](_Sample(KEYS.act(s.robot), encode(act)))

    def come_up(self) -> None:
        for rid in range(self.robots):
            self.tokens[KEYS.robot_alive_all](_Sample(KEYS.robot_alive(rid)))
        self.tokens[KEYS.pheromone_alive](_Sample(KEYS.pheromone_alive))


def _load(checkout: Path):
    """``checkout``'s world/server.py as a module beside this tree's."""
    name = "world._against_server"
    spec = importlib.util.spec_from_file_location(name, checkout / "world" / "server.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def run_once(server_module, robots: int, ticks: int, physics: bool) -> tuple[float, dict]:
    """CPU microseconds per tick from tick FROM_TICK on, and the run's totals."""
    world = World(load_scenario("fig4"), WorldConfig(), seed=1)
    options = server_module.ServerOptions(ticks=ticks, expected_robots=list(range(robots)),
                                          pheromone=True)
    session = _Session(robots)
    if next(iter(inspect.signature(server_module.WorldServer).parameters)) == "link":
        from antnav.world.zenoh_link import ZenohLink

        link = ZenohLink(session, KEYS)
        server = server_module.WorldServer(link, world, options)
        opened = link.open
        link.open = lambda: (opened(), session.come_up())
    else:  # the one-class server: WorldServer(session, world, options, keys)
        server = server_module.WorldServer(session, world, options, KEYS)
        declare = server._declare
        server._declare = lambda: (declare(), session.come_up())
    marks: dict[int, float] = {}
    step = world.step

    def timed_step(acts, on_moved=None):
        if world.tick in (FROM_TICK, ticks - 1):
            marks[world.tick] = time.process_time()
        if physics:
            step(acts, on_moved=on_moved)
        else:
            world.tick += 1
            if on_moved is not None:
                on_moved(list(world.robots), [100.0] * robots, [100.0] * robots)

    world.step = timed_step
    server.run()
    used = (marks[ticks - 1] - marks[FROM_TICK]) / (ticks - 1 - FROM_TICK)
    return used * 1e6, {k: v for k, v in world.totals().items() if isinstance(v, int)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/world_loop.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--ticks", type=int, default=4000)
    p.add_argument("--repeat", type=int, default=5, help="runs of each (default %(default)s)")
    p.add_argument("--no-physics", dest="physics", action="store_false",
                   help="leave World.step out: the loop and the messages alone")
    p.add_argument("--against", type=Path, default=None, metavar="CHECKOUT",
                   help="also run CHECKOUT's world/server.py, alternating with this tree's")
    args = p.parse_args(argv)
    if args.ticks <= FROM_TICK + 1:
        p.error(f"--ticks must be above {FROM_TICK + 1}")
    logging.disable(logging.WARNING)
    import antnav.world.server as this

    servers = {"this tree": this}
    if args.against is not None:
        servers = {"against": _load(args.against.resolve()), **servers}
    samples: dict[str, list[float]] = {name: [] for name in servers}
    totals: dict[str, dict] = {}
    for i in range(args.repeat):
        for name in (list(servers) if i % 2 == 0 else list(servers)[::-1]):
            us, totals[name] = run_once(servers[name], args.robots, args.ticks, args.physics)
            samples[name].append(us)
    for name, values in samples.items():
        print(f"{name:9}: {statistics.median(values):6.1f} us/tick median, {min(values):6.1f} "
              f"min, over {args.repeat} runs of {args.ticks - 1 - FROM_TICK} ticks "
              f"({args.robots} robots{'' if args.physics else ', no physics'})")
    if len(totals) == 2 and len(set(map(str, totals.values()))) != 1:
        print("the two runs' totals differ:", totals)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
