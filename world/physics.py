"""pymunk's per-tick calls without its Python layer: the world's physics hot path.

A world tick sets every body's velocity, steps the space a few times and reads every position
back. Through pymunk's properties and ``Space.step`` each is a Python frame or two around one
chipmunk call; here each is that chipmunk call (pymunk's own cffi ``lib``), which does the
same thing to the same bodies, so the motion is the same bits. ``Space.step``'s extra work
(deferred adds and removes, post-step callbacks, the mass check of new bodies) has nothing
to do in the world, which never asks for any of it; :func:`step_space` goes through pymunk
whenever some of it is pending.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable

import pymunk
from pymunk._chipmunk import lib  # type: ignore[import-not-found]  # cffi: no stub

_SPACE_STEP = lib.cpSpaceStep
_SET_VELOCITY = lib.cpBodySetVelocity
_GET_POSITION = lib.cpBodyGetPosition


def step_space(space: pymunk.Space, dt: float, substeps: int) -> None:
    """``space.step(dt)`` ``substeps`` times."""
    if (space._bodies_to_check or space._add_later or space._remove_later
            or space._post_step_callbacks or space.threaded):
        for _ in range(substeps):
            space.step(dt)
        return
    raw = space._space
    space._locked = True  # as Space.step: an add or remove meanwhile is deferred
    try:
        for _ in range(substeps):
            _SPACE_STEP(raw, dt)
        space._removed_shapes.clear()
    finally:
        space._locked = False


def new_body(x: float, y: float, radius: float) -> tuple[pymunk.Body, pymunk.Circle]:
    """A robot's body at (x, y): a frictionless, inelastic disc that does not rotate."""
    body = pymunk.Body(mass=1.0, moment=float("inf"))
    body.position = (x, y)
    shape = pymunk.Circle(body, radius)
    shape.friction = 0.0
    shape.elasticity = 0.0
    return body, shape


def set_velocity(body: pymunk.Body, vx: float, vy: float) -> None:
    """``body.velocity = (vx, vy)``."""
    _SET_VELOCITY(body._body, (vx, vy))


def positions(bodies: list[pymunk.Body]) -> tuple[list[float], list[float]]:
    """Every body's ``position`` as two lists (x, y), in the order given."""
    points = [_GET_POSITION(b._body) for b in bodies]
    return [p.x for p in points], [p.y for p in points]


def position(body: pymunk.Body) -> tuple[float, float]:
    """``body.position`` as a plain tuple."""
    p = _GET_POSITION(body._body)
    return p.x, p.y


ADD, REMOVE, PLACE = "add", "remove", "place"


class SpaceLog:
    """What a world does to its pymunk space after building it, in order: the bodies added,
    removed and put somewhere, and every body's velocity before each step. Replayed on a
    space built the same way (:func:`replay`), it makes the same space, to the last bit.

    A copy of a world needs it. pymunk copies and pickles a space by adding its bodies and
    shapes to a new one, at the same positions and velocities, but which contacts chipmunk
    finds in which order comes from the whole history of a space (its spatial index, its
    cached contact pairs): a body touching two others is pushed out of them in another order
    in the copy, which drifts from the original in the last bits, then as another run would.

    Its size: two floats per robot per tick (16 bytes; a 5-robot run of 40,000 ticks keeps
    3.2 MB); a replay steps the physics alone, about 10 us a tick (a copy of that run at its
    end takes 0.4 s)."""

    def __init__(self) -> None:
        #: Steps so far (a world tick's substeps are one step here).
        self.steps = 0
        #: Before each step, (vx, vy) of each body present, in robot-id order.
        self.velocities = array("d")
        #: (steps before it, ADD | REMOVE | PLACE, robot, x, y), in the order they were made.
        self.changes: list[tuple[int, str, int, float, float]] = []
        self._pending: list[float] = []  # the coming step's velocities (empty between steps)

    def setter(self) -> Callable[[pymunk.Body, float, float], None]:
        """:func:`set_velocity` for the coming step, which logs what it sets (each body
        present once, in id order); :meth:`stepped` after the step. (Appending to a list
        here costs about 0.1 us a robot and tick, a call into the log twice that.)"""
        push, raw = self._pending.append, _SET_VELOCITY

        def logged(body: pymunk.Body, vx: float, vy: float) -> None:
            raw(body._body, (vx, vy))
            push(vx)
            push(vy)
        return logged

    def stepped(self) -> None:
        """The space made a step, with the velocities set since the last one."""
        self.velocities.extend(self._pending)
        self._pending.clear()
        self.steps += 1

    def change(self, what: str, robot: int, x: float = 0.0, y: float = 0.0) -> None:
        """Log a body added (ADD, at x, y), removed (REMOVE) or put at (x, y) (PLACE)."""
        self.changes.append((self.steps, what, robot, x, y))


def replay(log: SpaceLog, space: pymunk.Space, radius: float, substeps: int,
           ) -> dict[int, tuple[pymunk.Body, pymunk.Circle]]:
    """Do to ``space``, a space built as the logging world built its own, what ``log``
    records, step by step; the robots' bodies and shapes present at the end, by robot."""
    bodies: dict[int, tuple[pymunk.Body, pymunk.Circle]] = {}
    order: list[pymunk.Body] = []
    changes = iter(log.changes)
    change = next(changes, None)
    velocities, at, dt = log.velocities, 0, 1.0 / substeps
    for step in range(log.steps + 1):
        changed = False
        while change is not None and change[0] == step:
            _, what, robot, x, y = change
            if what == ADD:
                body, shape = bodies[robot] = new_body(x, y, radius)
                space.add(body, shape)
            elif what == REMOVE:
                space.remove(*bodies.pop(robot))
            else:
                bodies[robot][0].position = (x, y)
            changed = True
            change = next(changes, None)
        if step == log.steps:
            break
        if changed:
            order = [bodies[robot][0] for robot in sorted(bodies)]
        for body in order:
            _SET_VELOCITY(body._body, (velocities[at], velocities[at + 1]))
            at += 2
        step_space(space, dt, substeps)
    if at != len(velocities):
        raise ValueError(f"a space log of {log.steps} steps does not add up: "
                         f"{len(velocities) - at} velocities left over")
    return bodies
