"""When a tick ends: the two clocks of a world.

Both send a tick's Senses and keep them (a robot back within its grace is sent its own
again), and say which Acts the tick plays. :class:`LockstepClock` waits for an Act from
every robot present for as long as it takes, sending a silent robot its Sense again every
:data:`SENSE_REPEAT_S`, or, with a tick deadline, lets a robot silent that long coast.
:class:`RealtimeClock` ends a tick after its wall-clock period and applies each robot's
newest command. Neither waits itself: the server's loop asks :meth:`patience` how long it
may wait for the next message and :meth:`poll` whether the tick is over.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from antnav.base.protocol import Act

from .intake import ActIntake
from .presence import Presence
from .readings import Readings
from .sim import World
from .wire import Link

log = logging.getLogger(__name__)

STALL_WARNING_S = 5.0
# chosen: how long a lockstep tick waits for a robot before it sends that robot its Sense
# again (one lost on a full link would stall the run for good; a slow robot just answers
# once, the repeat being taken as the same Sense).
SENSE_REPEAT_S = 2.0
# How often a tick whose Senses went without batched readings says its tick to the store
# again (world/tick) while it waits: a store that just came back learns where the world is.
TICK_REPEAT_S = 0.5
# The longest a lockstep world waits for one message before it looks at its timers.
POLL_S = 0.5
# chosen: while a lockstep tick has waited this long, the world says so every this often
# (a Status naming who is missing, and the give-up limit checked): a progress line that
# moves each second, for a run that only waits.
WAIT_REPORT_S = 1.0


class Clock:
    """What both clocks share: the tick in play, its Senses, and whom it waits for."""

    def __init__(self, world: World, link: Link, intake: ActIntake,
                 now: Callable[[], float]) -> None:
        self.world = world
        self.link = link
        self.intake = intake
        self._now = now
        self.tick: int | None = None  # the tick in play; None between ticks
        self.sent: dict[int, bytes] = {}  # its Senses, for a robot that comes back
        self.waiting: set[int] = set()  # the robots it was sent to that are still in the world
        # How long the loop may wait for a message when that never changes (else None:
        # ask patience()); read once per Act, so no call.
        self.fixed_patience: float | None = None
        self.senses_resent = 0  # Senses sent again to robots silent for SENSE_REPEAT_S
        self.deadline_misses = 0  # (robot, tick) pairs that coasted past the tick deadline

    @property
    def in_tick(self) -> bool:
        return self.tick is not None

    def open(self, tick: int, senses: dict[int, bytes], repeat_tick: bool) -> None:
        """Send tick ``tick``'s Senses (robot -> payload) and take its Acts.
        ``repeat_tick``: tell the store the tick again while waiting (lockstep)."""
        self.sent = senses
        for rid, payload in senses.items():
            self.link.send_sense(rid, payload)
        self.waiting = set(senses)
        self.tick = tick
        self.intake.open(tick)

    def missing(self) -> set[int]:
        return self.intake.missing(self.waiting)

    def send_again_to(self, rid: int) -> None:
        """Robot ``rid`` is back within its grace: what was sent while its link was down is
        lost, so it gets its Sense again unless it has answered (a robot that had answered
        it answers with the same Act, which is no duplicate)."""
        if self.tick is not None and rid in self.waiting and rid not in self.intake.acts \
                and rid in self.sent:
            self.link.send_sense(rid, self.sent[rid])

    def forget(self, rid: int) -> None:
        """Robot ``rid`` left: the tick no longer waits for it."""
        self.waiting.discard(rid)

    def _close(self, acts: dict[int, Act]) -> dict[int, Act]:
        self.tick = None
        self.intake.close()
        return acts

    def resumed(self) -> None:
        """A pause ended."""

    def patience(self) -> float:
        raise NotImplementedError

    def poll(self) -> dict[int, Act] | None:
        """The Acts the tick plays when it is over, else None."""
        raise NotImplementedError

    def stop(self) -> dict[int, Act] | None:
        """A stop arrived during the tick: the Acts to play it with, or None to leave it
        unplayed."""
        raise NotImplementedError


class LockstepClock(Clock):
    def __init__(self, world: World, link: Link, intake: ActIntake, presence: Presence,
                 readings: Readings, deadline_s: float | None,
                 now: Callable[[], float],
                 on_wait: Callable[[float], None] | None = None) -> None:
        super().__init__(world, link, intake, now)
        self.presence = presence
        self.readings = readings
        # None: wait as long as it takes, so a run depends on nothing but its seed.
        self.deadline_s = deadline_s
        self.fixed_patience = POLL_S if deadline_s is None else None
        # Told how long the tick has waited, every WAIT_REPORT_S once it has waited that long.
        self.on_wait = on_wait
        self._repeat_tick = False
        self._started = self._said = self._resent = self._warned = self._reported = 0.0
        self._due = 0.0  # nothing of the timers below is due before this

    def open(self, tick: int, senses: dict[int, bytes], repeat_tick: bool) -> None:
        super().open(tick, senses, repeat_tick)
        self._repeat_tick = repeat_tick
        self._started = self._said = self._resent = self._warned = self._reported = self._now()
        self._schedule()

    def patience(self) -> float:
        if self.deadline_s is None:
            return POLL_S
        return max(0.0, min(POLL_S, self._started + self.deadline_s - self._now()))

    def poll(self) -> dict[int, Act] | None:
        acts = self.intake.acts
        if not self.waiting - acts.keys():  # every robot has acted (once per Act: inline)
            return self._close(acts)
        now = self._now()
        if now < self._due:
            return None
        if self.deadline_s is not None and now - self._started >= self.deadline_s:
            self._coast_missing()
            return self._close(self.intake.acts)
        if self._repeat_tick and now - self._said > TICK_REPEAT_S:
            self.readings.say_tick()
            self._said = now
        if now - self._resent > SENSE_REPEAT_S:
            self._send_again()
            self._resent = now
        if now - self._warned > STALL_WARNING_S:
            log.warning("tick %d: still waiting for robots %s%s", self.tick,
                        sorted(self.missing()),
                        "" if self.deadline_s is not None else
                        " (python -m antnav.world --tick-deadline S ends such waits)")
            self._warned = now
        if self.on_wait is not None and now - self._reported >= WAIT_REPORT_S:
            self._reported = now
            self.on_wait(now - self._started)
        self._schedule()
        return None

    def _schedule(self) -> None:
        due = min(self._resent + SENSE_REPEAT_S, self._warned + STALL_WARNING_S)
        if self.on_wait is not None:
            due = min(due, self._reported + WAIT_REPORT_S)
        if self._repeat_tick:
            due = min(due, self._said + TICK_REPEAT_S)
        if self.deadline_s is not None:
            due = min(due, self._started + self.deadline_s)
        self._due = due

    def stop(self) -> dict[int, Act] | None:
        self._close({})
        return None  # a tick stopped during its wait is left unplayed rather than half-played

    def _send_again(self) -> None:
        """The Senses of robots still silent, again: the hub drops what a full link cannot
        take (antnav.base.transport.listener_qos), and a robot whose Sense was lost would
        otherwise be waited for forever. A robot that had it answers with the same Act,
        which is a resend, not a duplicate."""
        presence = self.presence
        for rid in sorted(self.missing()):
            if rid in presence.alive and rid not in presence.gone and rid in self.sent:
                self.link.send_sense(rid, self.sent[rid])
                self.senses_resent += 1

    def _coast_missing(self) -> None:
        """The tick deadline passed: every robot still silent coasts and misses the tick."""
        tick = self.tick
        assert tick is not None, "a deadline outside a tick"
        for rid in sorted(self.missing()):
            if rid in self.world.robots:
                self.world.robots[rid].stats.missed_ticks += 1
                self.intake.acts[rid] = Act.coast(tick, rid)
                self.deadline_misses += 1
                log.warning("tick %d: no act from robot %d within the %g s deadline; it "
                            "coasts", self.tick, rid, self.deadline_s)


class RealtimeClock(Clock):
    """A tick lasts 1/hz seconds whatever the robots do; each robot's newest command is
    applied, as a physical body keeps obeying its last one."""

    def __init__(self, world: World, link: Link, intake: ActIntake, hz: float,
                 now: Callable[[], float]) -> None:
        super().__init__(world, link, intake, now)
        self.period = 1.0 / hz
        self._ends: float | None = None  # when the tick in play ends

    def open(self, tick: int, senses: dict[int, bytes], repeat_tick: bool) -> None:
        super().open(tick, senses, repeat_tick)
        ends = self._now() if self._ends is None else self._ends
        self._ends = ends + self.period

    def patience(self) -> float:
        assert self._ends is not None, "patience() before open()"
        return max(0.0, self._ends - self._now())

    def poll(self) -> dict[int, Act] | None:
        assert self._ends is not None, "poll() before open()"
        now = self._now()
        if now < self._ends:
            return None
        if now - self._ends > self.period:
            self._ends = now  # fell behind: do not race to catch up
        return self._close(self._commands())

    def stop(self) -> dict[int, Act] | None:
        return self._close(self._commands())  # stop: finish after the current tick

    def resumed(self) -> None:
        self._ends = None  # the pause is no missed period

    def _commands(self) -> dict[int, Act]:
        acts = {}
        for rid in self.waiting:
            if rid not in self.world.robots:
                continue
            if rid not in self.intake.acts:
                self.world.robots[rid].stats.missed_ticks += 1
            # A command is applied once; a robot with nothing new coasts on, keeping its
            # heading and speed, as a body whose motors run on.
            acts[rid] = self.intake.take_latest(rid) or Act.coast(self.world.tick, rid)
        return acts
