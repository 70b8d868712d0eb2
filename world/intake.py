"""Act intake: every Act that arrives is decoded, checked against the tick in play, and taken
or refused; a refusal is counted by reason and told to the robot of its key
(``robot/<id>/error``), at most :data:`ERRORS_PER_TICK` times a tick.

An Act can only answer a Sense that went out: between two ticks (before the first, while
paused, while a played tick is written) there is none to answer, so an Act then is refused
(``wrong_tick``), never stored.
"""

from __future__ import annotations

from antnav.base.protocol import (
    ACT_REFUSALS,
    Act,
    ActRefusal,
    ActRefused,
    Keys,
    ProtocolError,
    encode,
)
from antnav.base.transport import Rejections

from .sim import World
from .wire import ActArrived, Link

# At most this many refusals a robot is told of per tick (robot/<id>/error): a robot's garbage
# must not turn the world into an amplifier.
ERRORS_PER_TICK = 3


class ActIntake:
    def __init__(self, world: World, link: Link, rejections: Rejections,
                 realtime: bool) -> None:
        self.world = world
        self.link = link
        self.rejections = rejections
        self.realtime = realtime
        self.refusals: dict[str, int] = dict.fromkeys(ACT_REFUSALS, 0)
        self.acts: dict[int, Act] = {}  # the tick in play's Acts, by robot
        # Real time: each robot's newest command not yet applied, whatever tick it answered.
        self.latest: dict[int, Act] = {}
        self.open_tick: int | None = None  # the tick whose Senses are out; None between ticks
        self.newest_sent: int | None = None  # the newest tick whose Senses went out
        self._told: dict[int, int] = {}  # robot -> refusals told during _told_tick
        self._told_tick: int | None = None

    def open(self, tick: int) -> None:
        """Tick ``tick``'s Senses have gone out: take its Acts."""
        self.acts = {}
        self.open_tick = self.newest_sent = tick

    def close(self) -> dict[int, Act]:
        """The tick is over: its Acts, and none taken until the next opens."""
        self.open_tick = None
        return self.acts

    def missing(self, robots: set[int]) -> set[int]:
        return robots - self.acts.keys()

    def receive(self, key: str, payload: bytes) -> None:
        """The Act ``payload`` arrived on ``key``."""
        self.take(ActArrived(key, payload))

    def take(self, arrival: ActArrived) -> None:
        """An Act arrived (the loop hands each straight here: the path every Act takes)."""
        key, payload = arrival
        try:
            act = Act.from_wire(payload)
        except ProtocolError as exc:
            self._refuse(key, "malformed", str(exc))
            return
        try:
            wrong_key = Keys.robot_of(key) != act.robot
        except ProtocolError:
            wrong_key = True
        if wrong_key:
            self._refuse(key, "wrong_key", f"act for robot {act.robot} published on {key}")
        elif act.robot not in self.world.robots:
            self._refuse(key, "unknown_robot", f"unknown robot {act.robot}")
        elif self.realtime:
            self._take_latest(key, act)
        elif act.tick != self.open_tick:
            self._refuse(key, "wrong_tick", self._wrong_tick(act))
        elif act.robot in self.acts:
            if act == self.acts[act.robot]:
                return  # the same Act again (resent for a Sense sent twice): nothing new
            self._refuse(key, "duplicate", f"second act from robot {act.robot} this tick "
                                           f"(two processes with the same id?)")
        else:
            self.acts[act.robot] = act

    def _take_latest(self, key: str, act: Act) -> None:
        """Real time: a late answer is still the robot's latest command."""
        if self.newest_sent is None or act.tick > self.newest_sent:
            self._refuse(key, "wrong_tick", self._wrong_tick(act))
            return
        if act.tick == self.open_tick:
            self.acts[act.robot] = act
        previous = self.latest.get(act.robot)
        if previous is None or act.tick >= previous.tick:
            self.latest[act.robot] = act

    def take_latest(self, rid: int) -> Act | None:
        """Real time: robot ``rid``'s newest command, applied once."""
        return self.latest.pop(rid, None)

    def _wrong_tick(self, act: Act) -> str:
        detail = f"robot {act.robot} answered tick {act.tick} during tick {self.world.tick}"
        return detail if self.open_tick is not None else f"{detail}, before its Senses went out"

    def _refuse(self, key: str, reason: ActRefusal, detail: str) -> None:
        """Count a refused Act by reason and tell the robot of the key why, at most
        ERRORS_PER_TICK times a tick; a key that names no robot gets no answer."""
        self.refusals[reason] += 1
        self.rejections.reject("robot/act", detail)
        try:
            rid = Keys.robot_of(key)
        except ProtocolError:
            return
        tick = self.world.tick
        if tick != self._told_tick:  # a new tick: each robot may be told again
            self._told.clear()
            self._told_tick = tick
        told = self._told.get(rid, 0)
        if told >= ERRORS_PER_TICK:
            return
        self._told[rid] = told + 1
        self.link.send_error(rid, encode(ActRefused(tick=tick, robot=rid, reason=reason,
                                                    detail=detail)))
