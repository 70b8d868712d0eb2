"""What the world asks of the pheromone store and tells it: every robot's reading of a tick
in one batched query (``pheromone/read_all``), asked as soon as the bodies have moved so
the store answers while the world senses; the fallback when no store answers (robots ask for
their own, the store is told the tick on ``world/tick``); and the late re-read that keeps the
world's diagnostics (time on pheromone) whole.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

from antnav.base.protocol import (
    PheromoneBatchQuery,
    PheromoneBatchReading,
    ProtocolError,
    Sense,
    SenseReading,
    WorldTick,
    encode,
)
from antnav.base.transport import Rejections

from .sim import World
from .wire import Link

log = logging.getLogger(__name__)


class Readings:
    def __init__(self, world: World, link: Link, rejections: Rejections, *, pheromone: bool,
                 batched: bool, ticks: int) -> None:
        """``pheromone``: robots read and deposit; ``batched``: the world fetches their
        readings (lockstep only: in real time a robot reads when it acts)."""
        self.world = world
        self.link = link
        self.rejections = rejections
        self.pheromone = pheromone
        self.batched = pheromone and batched
        self.ticks = ticks
        # The batched read of the next tick, asked as soon as the bodies moved: (query, replies).
        self._next: tuple[PheromoneBatchQuery, Iterable[bytes | None]] | None = None
        # A tick whose batched read went unanswered, asked again for the world's own
        # diagnostics once the robots have acted.
        self._late: PheromoneBatchQuery | None = None
        # What World.step calls once the bodies have moved (None: nothing to ask).
        self.on_moved: Callable[[list[int], list[float], list[float]], None] | None = (
            self.ask_next if self.batched else None)
        self.fallbacks = 0  # ticks whose readings robots had to ask for themselves
        self.unseen = 0  # ticks whose readings the diagnostics never got

    def for_tick(self, senses: dict[int, Sense]) -> bool:
        """Before the Senses of a tick go out: attach every robot's reading when the store
        answered the batched read; otherwise tell the store the tick (it then accepts this
        tick's reads and deposits). True when the store must be told again while the
        tick waits (a store that comes back learns where the world is)."""
        if not self.pheromone:
            return False
        if self.batched and self._attach(senses):
            return False
        self.say_tick()
        return True

    def say_tick(self) -> None:
        self.link.say_tick(encode(WorldTick(tick=self.world.tick)))

    def ask_next(self, robots: list[int], xs: list[float], ys: list[float]) -> None:
        """Ask the store for every reading of the coming tick. Positions are final once the
        bodies have moved, and every deposit of this tick is acknowledged (robots act only
        after their acks), so the answer is what the robots would get asking themselves at
        the start of the next tick."""
        tick = self.world.tick + 1
        if tick >= self.ticks:
            return  # the last tick was played: no reads left to ask
        query = PheromoneBatchQuery(tick=tick, robots=list(robots), x=xs, y=ys)
        self._next = (query, self.link.ask_readings(encode(query)))

    def _attach(self, senses: dict[int, Sense]) -> bool:
        """Every robot's reading of this tick, inside its Sense: one round trip a tick instead
        of one per robot. Without an answer (no store, one restarting, one without a batched read)
        the Senses go without, and each robot asks for its own, with its own patience."""
        order = list(senses)
        asked, self._next = self._next, None
        if asked is not None and asked[0].tick == self.world.tick and asked[0].robots == order:
            query, replies = asked  # asked while the world sensed (ask_next)
        else:  # the first tick, or robots joined or left since: ask now
            query = PheromoneBatchQuery(tick=self.world.tick, robots=order,
                                        x=[senses[r].x for r in order],
                                        y=[senses[r].y for r in order])
            replies = self.link.ask_readings(encode(query))
        batch = self._reply(query, replies)
        if batch is None:
            self.fallbacks += 1
            self._late = query
            return False
        for rid, kind, conc in zip(order, batch.kinds, batch.concentrations):
            senses[rid].reading = SenseReading(kind=kind, concentration=conc)
        # The world's diagnostics (time on pheromone) from the readings the robots get.
        self.world.note_readings(dict(zip(order, batch.concentrations)))
        return True

    def _reply(self, query: PheromoneBatchQuery,
               replies: Iterable[bytes | None]) -> PheromoneBatchReading | None:
        """The store's answer to ``query`` among ``replies``, or None."""
        for payload in replies:
            if payload is None:
                continue
            try:
                batch = PheromoneBatchReading.from_wire(payload)
                if batch.tick != query.tick or len(batch.kinds) != len(query.robots):
                    raise ProtocolError(f"a batch of {len(batch.kinds)} readings for tick "
                                        f"{batch.tick}, asked {len(query.robots)} for "
                                        f"{query.tick}")
            except ProtocolError as exc:
                self.rejections.reject("pheromone/read_all reply", exc)
                continue
            return batch
        return None

    def note_late(self) -> None:
        """The readings of a tick whose batched read the robots did without, asked again
        now that they have acted: the store that answered them is up (one restarted
        meanwhile included), and nothing has read the next tick yet, so the answer is what
        the robots got. Rare (a store away or restarting), so a blocking round trip."""
        query, self._late = self._late, None
        if query is None:
            return
        batch = self._reply(query, self.link.ask_readings(encode(query)))
        if batch is None:
            self.unseen += 1
            return
        self.world.note_readings(dict(zip(query.robots, batch.concentrations)))

    def report(self) -> None:
        if self.fallbacks:
            log.warning("%d ticks went without batched readings (no store answered "
                        "pheromone/read_all); robots asked for theirs", self.fallbacks)
        if self.unseen:
            log.warning("%d ticks' pheromone readings are missing from pheromone_share (the "
                        "store answered neither batched read)", self.unseen)
