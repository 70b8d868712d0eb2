"""What a robot's controller is: the protocol the learning classifier system (:class:`Brain`)
keeps, and that a controller of your own (a Braitenberg vehicle, a hand-written policy) keeps
to run in its place, in-process (``antnav.Swarm(brains=...)``) or as its own robot process
over Zenoh (:func:`antnav.serve`), unchanged.

A controller is made once per robot, by a factory (a class is one) called as
``factory(robot, seed, body)``: the robot's id, the run's seed and what it must know of its
body (:class:`~antnav.base.settings.brain_config.BodyInfo`, as the world announces it in
``world/info``: ``max_turn``, ``ir_max``, ``light_max``, the light sensors' directions). A
controller that draws random numbers takes them from :func:`robot_rng` ``(seed, robot)``, so
a run is reproducible by its seed. Each tick it is called twice:

- ``observe(sense)``: the tick's :class:`~antnav.base.protocol.Sense` (ir and light
  readings, pose x/y/heading, speed, current target, and the events the last movement
  caused); it returns the pheromone deposits to make this tick: an iterable of
  ``(kind, points)`` pairs (``"attractive"`` or ``"repulsive"``, a list of ``(x, y)``), or of
  :class:`~antnav.base.protocol.Deposit` (its ``seq`` is numbered for it), at most
  :data:`MAX_DEPOSITS_PER_TICK`; none when the run's pheromone is off;
- ``decide(reading)``: the pheromone under the robot this tick (a
  :class:`~antnav.base.protocol.SenseReading`: ``kind``, ``concentration``; None when the run
  has pheromone off), after every robot's deposits of earlier ticks; it returns a
  :class:`Command` (``turn`` in degrees, + clockwise, within ±``body.max_turn``;
  ``speed_step`` -1, 0 or +1) or an :class:`~antnav.base.protocol.Act`.

What it returns is checked (:class:`Controlled`): a wrong type is a TypeError, a value out
of range a ValueError, each naming the controller, the robot and the tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias, runtime_checkable

import msgspec

from antnav.base.protocol import (
    DEPOSIT_KINDS,
    MAX_DEPOSIT_POINTS,
    UNSET,
    Act,
    Deposit,
    PheromoneReading,
    Sense,
    SenseReading,
)
from antnav.base.settings.brain_config import BodyInfo

from .brain import robot_rng

__all__ = ["Brains", "Command", "Controller", "ControllerFactory", "Controlled",
           "MAX_DEPOSITS_PER_TICK", "controller_name", "robot_rng"]

#: Deposit batches a controller may make in one tick (the LCS makes at most 3); a robot
#: process numbers its batches from SEQ_PER_TICK per tick after a restart, above this.
MAX_DEPOSITS_PER_TICK = 3


@dataclass(frozen=True)
class Command:
    """A controller's command for this tick: ``turn`` degrees (+ clockwise, to the right;
    within ±``body.max_turn``) and ``speed_step`` (-1 slow down, 0 keep, +1 speed up one
    step)."""

    turn: float
    speed_step: int = 0


@runtime_checkable
class Controller(Protocol):
    """One robot's controller: what it sees each tick and what it returns (module doc)."""

    def observe(self, sense: Sense, /) -> Iterable[Any]:
        """Take in the tick's readings and events; return this tick's deposits."""
        ...

    def decide(self, reading: SenseReading | None, /) -> Command | Act:
        """This tick's command, given the pheromone under the robot (None: pheromone off)."""
        ...


#: Makes a robot's controller: ``factory(robot, seed, body)``; a controller class is one.
ControllerFactory: TypeAlias = Callable[[int, int, BodyInfo], Controller]
#: ``Swarm(brains=...)``: one factory for every robot, {robot id: factory (None: the LCS)}
#: for some, or None (every robot the LCS).
Brains: TypeAlias = "ControllerFactory | Mapping[int, ControllerFactory | None] | None"


def controller_name(controller: object) -> str:
    """The qualified name of a controller's class, as summary.json records it."""
    cls = type(controller)
    return f"{cls.__module__}.{cls.__qualname__}"


class Controlled:
    """A user's controller behind the interface the robot's loops drive (the in-process
    :class:`antnav.Swarm` and the robot process's :class:`~antnav.robot.node.RobotNode`):
    what it returns is checked and made into the protocol's Deposit and Act messages."""

    def __init__(self, controller: Controller, robot: int, body: BodyInfo,
                 pheromone: bool = True) -> None:
        for method in ("observe", "decide"):
            if not callable(getattr(controller, method, None)):
                raise TypeError(f"controller {controller_name(controller)} for robot {robot} "
                                f"has no {method}() method: a controller needs observe(sense) "
                                f"and decide(reading) (antnav.robot.controller)")
        self.controller = controller
        self.name = controller_name(controller)
        self.robot = robot
        self.body = body
        self.pheromone = pheromone
        self._seq = 0
        self._tick = -1

    def _where(self) -> str:
        return f"controller {self.name} (robot {self.robot}, tick {self._tick})"

    def observe(self, sense: Sense) -> list[Deposit]:
        self._tick = sense.tick
        if sense.reading is not UNSET:  # the reading goes to decide(), in both run modes
            sense = msgspec.structs.replace(sense, reading=UNSET)
        made = self.controller.observe(sense)
        if made is None:
            return []
        try:
            items = list(made)
        except TypeError:
            raise TypeError(f"{self._where()}: observe() returned {made!r} "
                            f"({type(made).__name__}), not a list of deposits") from None
        if len(items) > MAX_DEPOSITS_PER_TICK:
            raise ValueError(f"{self._where()}: observe() returned {len(items)} deposits, at "
                             f"most {MAX_DEPOSITS_PER_TICK} a tick")
        deposits = [self._deposit(item) for item in items]
        if not self.pheromone:
            return []
        return [d for d in deposits if d.points]

    def _deposit(self, item: object) -> Deposit:
        if isinstance(item, Deposit):
            kind, points = item.kind, item.points
        elif isinstance(item, tuple) and len(item) == 2:
            kind, points = item
        else:
            raise TypeError(f"{self._where()}: a deposit must be a (kind, points) pair or a "
                            f"Deposit, got {item!r} ({type(item).__name__})")
        if kind not in DEPOSIT_KINDS:
            raise ValueError(f"{self._where()}: deposit kind must be one of "
                             f"{', '.join(map(repr, DEPOSIT_KINDS))}, got {kind!r}")
        try:
            pts = [(float(x), float(y)) for x, y in points]
        except (TypeError, ValueError):
            raise TypeError(f"{self._where()}: deposit points must be (x, y) number pairs, "
                            f"got {points!r}") from None
        if len(pts) > MAX_DEPOSIT_POINTS or not all(math.isfinite(x) and math.isfinite(y)
                                                     for x, y in pts):
            raise ValueError(f"{self._where()}: deposit points must be finite, at most "
                             f"{MAX_DEPOSIT_POINTS}")
        if not pts or not self.pheromone:
            return Deposit(tick=self._tick, robot=self.robot, seq=0, kind=kind, points=[])
        batch = Deposit(tick=self._tick, robot=self.robot, seq=self._seq, kind=kind,
                        points=pts)
        self._seq += 1
        return batch

    def decide(self, reading: PheromoneReading | SenseReading | None = None) -> Act:
        if reading is not None and not self.pheromone:
            reading = None
        if isinstance(reading, PheromoneReading):  # a robot process's own read
            reading = SenseReading(kind=reading.kind, concentration=reading.concentration)
        command = self.controller.decide(reading)
        if isinstance(command, Act):
            if command.tick != self._tick or command.robot != self.robot:
                raise ValueError(f"{self._where()}: decide() returned an Act for robot "
                                 f"{command.robot}, tick {command.tick}")
            turn, step = command.turn, command.speed_step
        elif isinstance(command, Command):
            turn, step = command.turn, command.speed_step
        else:
            raise TypeError(f"{self._where()}: decide() returned {command!r} "
                            f"({type(command).__name__}), not a Command or an Act")
        if isinstance(turn, bool) or not isinstance(turn, int | float):
            raise TypeError(f"{self._where()}: turn must be a number of degrees, got "
                            f"{turn!r} ({type(turn).__name__})")
        limit = self.body.max_turn
        if not math.isfinite(turn) or abs(turn) > limit:
            raise ValueError(f"{self._where()}: turn {turn!r} is outside ±{limit:g} degrees "
                             f"(body.max_turn)")
        if isinstance(step, bool) or not isinstance(step, int):
            raise TypeError(f"{self._where()}: speed_step must be an int (-1, 0 or +1), got "
                            f"{step!r} ({type(step).__name__})")
        if step not in (-1, 0, 1):
            raise ValueError(f"{self._where()}: speed_step must be -1, 0 or +1, got {step}")
        if isinstance(command, Act):
            return command
        return Act(tick=self._tick, robot=self.robot, turn=float(turn), speed_step=int(step),
                   retrace=0, events=[])

    def skip_deposit_numbers(self, first: int) -> None:
        """Number the next deposit batch at least ``first`` (as Brain's)."""
        self._seq = max(self._seq, int(first))


def factories(brains: Brains | object, robots: int) -> dict[int, ControllerFactory]:
    """``Swarm(brains=...)`` as {robot id: factory} for the robots that run a controller of
    their own (the others run the LCS): None (every robot the LCS), one factory (every
    robot), or a mapping {robot id: factory or None}."""
    if brains is None:
        return {}
    if isinstance(brains, Mapping):
        chosen: dict[int, ControllerFactory] = {}
        for rid, factory in brains.items():
            if isinstance(rid, bool) or not isinstance(rid, int):
                raise TypeError(f"brains: robot ids must be integers, got {rid!r} "
                                f"({type(rid).__name__})")
            if not 0 <= rid < robots:
                raise ValueError(f"brains: robot {rid} is not in this swarm of {robots} "
                                 f"(ids 0..{robots - 1})")
            if factory is None:
                continue
            if not callable(factory):
                raise TypeError(f"brains[{rid}] must be a controller class or factory, got "
                                f"{factory!r} ({type(factory).__name__})")
            chosen[rid] = factory
        return chosen
    if callable(brains):
        return dict.fromkeys(range(robots), brains)
    raise TypeError(f"brains must be a controller class or factory, or a mapping {{robot id: "
                    f"factory}}, got {brains!r} ({type(brains).__name__})")
