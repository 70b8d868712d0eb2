"""Who is there: the robots whose liveliness token is up, the store, the recorder; robots in
their grace period after their token went; robots that came up during a tick (they enter
at the next one); the ids ``world/join`` handed out.

Pure bookkeeping, no I/O: the server's loop asks it and acts (adds, removes, resends).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

log = logging.getLogger(__name__)


class Presence:
    def __init__(self, grace_s: float | None, now: Callable[[], float]) -> None:
        # None: a robot whose token went keeps its seat for as long as it takes (lockstep: a
        # partition of any length is a pause); else it leaves after this many seconds.
        self.grace_s = grace_s
        self._now = now
        self.alive: set[int] = set()  # robots whose token is up
        self.store_alive = False
        self.recorder_alive = False
        self.joining: set[int] = set()  # came up during a tick; enter at the next one
        self.gone: dict[int, float] = {}  # robot -> when its token went (in its grace)
        self.reserved: set[int] = set()  # ids handed out by world/join
        self.leaving: set[int] = set()  # said they leave for good: no seat kept for them

    def robot_up(self, rid: int, in_world: bool, ticking: bool) -> float | None:
        """Robot ``rid``'s token is up. Back within its grace: how long it was away (it
        never left); else None, and a robot new to a ticking world joins at the next tick
        (before tick 0 arrivals are only noted)."""
        self.alive.add(rid)
        self.leaving.discard(rid)  # up again: it has not left
        since = self.gone.pop(rid, None)
        if since is not None:
            return self._now() - since
        if ticking and not in_world:
            self.joining.add(rid)
        return None

    def robot_down(self, rid: int, in_world: bool, tick: int) -> bool:
        """Robot ``rid``'s token went. True: it leaves now (no grace); otherwise it stays in
        the world until :meth:`expired` says its grace is over, unless it comes back."""
        self.alive.discard(rid)
        self.joining.discard(rid)
        if not in_world:
            return False
        if rid in self.leaving or (self.grace_s is not None and self.grace_s <= 0):
            self.leaving.discard(rid)
            return True
        self.gone[rid] = self._now()
        if self.grace_s is None:
            log.warning("robot %d's presence went at tick %d; its seat is kept and the world "
                        "waits for it", rid, tick)
        else:
            log.warning("robot %d's presence went at tick %d; it leaves unless it is back "
                        "within %g s", rid, tick, self.grace_s)
        return False

    def robot_leaves(self, rid: int, in_world: bool) -> bool:
        """Robot ``rid`` said it leaves for good. True: it leaves now (its token is gone
        already); otherwise it leaves when its token goes, with no seat kept."""
        if not in_world:
            return False
        if rid in self.gone:
            del self.gone[rid]
            return True
        self.leaving.add(rid)
        return False

    def expired(self) -> list[int]:
        """The robots whose grace has just run out: they leave (never, with no grace)."""
        if not self.gone or self.grace_s is None:
            return []
        now = self._now()
        over = [rid for rid, since in self.gone.items() if now - since >= self.grace_s]
        for rid in over:
            del self.gone[rid]
        return over

    def take_joining(self) -> list[int]:
        """The robots to enter the world now, in id order (pymunk's results depend on the
        order bodies enter, and a run must not depend on the order robots came up in)."""
        joining = sorted(self.joining)
        self.joining.clear()
        return joining

    def join_later(self, robots: Iterable[int]) -> None:
        self.joining.update(robots)

    def reserve(self, ids: Iterable[int]) -> None:
        """Ids handed out before (a resumed world's checkpoint keeps them)."""
        self.reserved.update(ids)

    def note_store(self, present: bool) -> None:
        self.store_alive = present

    def note_recorder(self, present: bool) -> None:
        self.recorder_alive = present

    def ready(self, robots: set[int], store: bool, recorder: bool) -> bool:
        """``robots`` are up, and the store and the recorder where they are needed."""
        return (robots <= self.alive and (self.store_alive or not store)
                and (self.recorder_alive or not recorder))

    def missing(self, robots: set[int], store: bool, recorder: bool) -> list[str]:
        names = [f"robot {r}" for r in sorted(robots - self.alive)]
        if store and not self.store_alive:
            names.append("the pheromone store")
        if recorder and not self.recorder_alive:
            names.append("the recorder")
        return names

    def hand_out(self, held: Iterable[int]) -> int:
        """An id for a robot that has none (``world/join``): the smallest that nobody holds,
        has held in this run (``held``), or was promised before."""
        taken = self.alive | set(held) | self.reserved
        rid = next(i for i in range(len(taken) + 1) if i not in taken)
        self.reserved.add(rid)
        return rid
